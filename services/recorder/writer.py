"""Fabric samples into MCAP: one JSON channel per key, one JSON Schema per model, for Foxglove."""

from __future__ import annotations

import json
import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Literal

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer

from schemas import registry

log = logging.getLogger(__name__)

Compression = Literal["zstd", "none"]
_COMPRESSION = {"zstd": CompressionType.ZSTD, "none": CompressionType.NONE}
# What Foxglove needs to show a channel whose model we do not know: any JSON object.
PERMISSIVE_SCHEMA = b'{"type": "object"}'
_UINT32 = 0xFFFF_FFFF
_UINT64_LIMIT = 1 << 64


class NotAnObject(ValueError):
    """A payload that is not a JSON object: nothing Foxglove could show on a JSON channel."""


@dataclass
class RecordingCounts:
    by_key: Counter[str] = field(default_factory=Counter)
    skipped: int = 0

    @property
    def written(self) -> int:
        return sum(self.by_key.values())


@dataclass(frozen=True)
class Stamp:
    publish_time_ns: int
    sequence: int


class RecordingWriter:
    """Owns one mcap Writer, which has no locking: call it from one thread only."""

    def __init__(self, stream: BinaryIO, chunk_size: int = 1024 * 1024,
                 compression: Compression = "zstd") -> None:
        self._stream = stream
        self._writer = Writer(stream, chunk_size=chunk_size,
                              compression=_COMPRESSION[compression])
        self._writer.start(profile="", library="orchard-recorder")
        self._writer.flush()  # the header on disk at once: the file reads as MCAP from the start
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._warned: set[str] = set()
        self._finished = False
        self.counts = RecordingCounts()

    @classmethod
    def create(cls, path: str | Path, chunk_size: int = 1024 * 1024,
               compression: Compression = "zstd") -> RecordingWriter:
        """A new file: never overwrites an earlier recording (FileExistsError)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            stream = path.open("xb")
        except FileExistsError as exc:
            raise FileExistsError(f"{path} exists: the recorder never overwrites a recording") \
                from exc
        return cls(stream, chunk_size, compression)

    def write(self, key: str, payload: bytes, log_time_ns: int) -> bool:
        """Record one sample; a payload that is not a JSON object is counted and skipped."""
        try:
            stamp = read_stamp(payload, default_ns=log_time_ns)
        except NotAnObject as exc:
            self._skip(key, exc)
            return False
        self._writer.add_message(self._channel(key), log_time=log_time_ns, data=payload,
                                 publish_time=stamp.publish_time_ns, sequence=stamp.sequence)
        self.counts.by_key[key] += 1
        return True

    def flush(self) -> None:
        """Close the chunk in progress so that what was written so far survives a crash."""
        self._writer.flush()

    def close(self) -> None:
        """Write the summary and close the file; safe to call twice."""
        if self._finished:
            return
        self._finished = True
        try:
            self._writer.finish()
        finally:
            self._stream.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def _channel(self, key: str) -> int:
        channel_id = self._channels.get(key)
        if channel_id is None:
            channel_id = self._writer.register_channel(
                key, message_encoding=MessageEncoding.JSON, schema_id=self._schema(key))
            self._channels[key] = channel_id
        return channel_id

    def _schema(self, key: str) -> int:
        name, data = schema_for_key(key)
        schema_id = self._schemas.get(name)
        if schema_id is None:
            schema_id = self._writer.register_schema(name, SchemaEncoding.JSONSchema, data)
            self._schemas[name] = schema_id
        return schema_id

    def _skip(self, key: str, exc: Exception) -> None:
        self.counts.skipped += 1
        # One warning per key: a misbehaving publisher must not flood the log.
        level = logging.DEBUG if key in self._warned else logging.WARNING
        self._warned.add(key)
        log.log(level, "skipped a sample on %s: %s", key, exc)


def schema_for_key(key: str) -> tuple[str, bytes]:
    """(schema name, JSON Schema) for a key: its registered model's, or a permissive one."""
    model = registry.model_for_key(key)
    if model is None:
        return key, PERMISSIVE_SCHEMA
    return registry.schema_name(model), registry.json_schema(model).encode()


def read_stamp(payload: bytes, default_ns: int) -> Stamp:
    """The sender's header stamp and sequence; `default_ns` and 0 for an object without one."""
    try:
        message = json.loads(payload)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise NotAnObject(f"not JSON ({exc})") from exc
    if not isinstance(message, dict):
        raise NotAnObject(f"JSON {type(message).__name__}, not an object")
    header: Any = message.get("header")
    try:
        stamp = header["stamp"]
        ns = int(stamp["sec"]) * 1_000_000_000 + int(stamp["nsec"])
        sequence = int(header["sequence"]) & _UINT32
    except (TypeError, KeyError, ValueError):
        return Stamp(default_ns, 0)
    return Stamp(ns if 0 <= ns < _UINT64_LIMIT else default_ns, sequence)
