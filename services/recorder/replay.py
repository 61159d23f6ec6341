"""Reading recordings back: what a file holds (`summarize`) and its messages again (`replay`).

A finished file is read through its summary and indexes; a file whose writer died (no summary)
is read front to back up to the last complete chunk, and reported as incomplete.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable, Generator, Iterator
from contextlib import closing, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import NonSeekingReader, SeekingReader
from mcap.records import Channel, Message, MessageIndex, Schema
from mcap.stream_reader import StreamReader
from mcap.summary import Summary

# What the mcap reader raises on a damaged or cut-off file (OSError: a seek before the start).
_DAMAGED = (McapError, struct.error, ValueError, zstandard.ZstdError, OSError)


class RecordingError(ValueError):
    """A file that cannot be read as an MCAP recording, with a message that says why."""


@dataclass
class ChannelStats:
    topic: str
    schema: str
    schema_encoding: str
    message_encoding: str
    count: int = 0
    first_log_time_ns: int | None = None
    last_log_time_ns: int | None = None

    def seen(self, log_time_ns: int) -> None:
        if self.first_log_time_ns is None or log_time_ns < self.first_log_time_ns:
            self.first_log_time_ns = log_time_ns
        if self.last_log_time_ns is None or log_time_ns > self.last_log_time_ns:
            self.last_log_time_ns = log_time_ns


def summarize(path: str | Path) -> dict[str, Any]:
    """Channels (topic, schema, encodings, count, first and last log time), totals, and whether
    the file was finished (`complete`); raises RecordingError for a file that is no recording."""
    with _open(path) as stream:
        summary = _finished_summary(stream)
        if summary is not None and _indexed(summary):
            channels, complete = _stats_from_indexes(stream, summary), True
        else:
            channels, complete = _stats_from_scan(stream)
    return _report(Path(path), channels, complete)


def replay(path: str | Path, publish: Callable[[str, bytes], None], speed: float = 1.0,
           stop: threading.Event | None = None, clock: Callable[[], float] = time.monotonic,
           sleep: Callable[[float], object] | None = None) -> int:
    """Publish every message on its original key in log-time order, the original gaps divided by
    `speed` (<= 0: as fast as possible), until done or `stop` is set; the number published."""
    if sleep is None:
        sleep = stop.wait if stop is not None else time.sleep
    stopped = stop.is_set if stop is not None else lambda: False
    published = 0
    start: tuple[int, float] | None = None  # (first log time, clock then)
    with closing(messages_in_log_order(path)) as messages:  # the file closes on a stop too
        for topic, log_time_ns, data in messages:
            if speed > 0:
                start = start or (log_time_ns, clock())
                delay = start[1] + (log_time_ns - start[0]) / 1e9 / speed - clock()
                if delay > 0:
                    sleep(delay)
            if stopped():
                break
            publish(topic, data)
            published += 1
    return published


@contextmanager
def _open(path: str | Path) -> Iterator[IO[bytes]]:
    try:
        # The `with` below closes it; this `try` only names a failure to open.
        stream = Path(path).open("rb")  # noqa: SIM115
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read ({exc.strerror})") from exc
    with stream:
        try:
            SeekingReader(stream)  # reads the magic
        except EndOfFile as exc:
            raise RecordingError(f"{path}: not an MCAP file (too short for the header)") from exc
        except _DAMAGED as exc:
            raise RecordingError(f"{path}: not an MCAP file ({exc})") from exc
        yield stream


def _finished_summary(stream: IO[bytes]) -> Summary | None:
    """The summary section, or None where the writer never wrote it (the file was cut off)."""
    try:
        return SeekingReader(stream).get_summary()
    except _DAMAGED:
        return None


def _indexed(summary: Summary) -> bool:
    if summary.statistics is None:
        return False
    if not summary.chunk_indexes:
        return summary.statistics.message_count == 0
    return all(index.message_index_offsets for index in summary.chunk_indexes)


def _stats_from_indexes(stream: IO[bytes], summary: Summary) -> list[ChannelStats]:
    """Counts from the statistics, first and last times from the message indexes: no chunk
    is decompressed, so a large recording summarises at once."""
    assert summary.statistics is not None
    stats = {cid: _channel_stats(summary.schemas.get(ch.schema_id), ch)
             for cid, ch in summary.channels.items()}
    for chunk in summary.chunk_indexes:
        for channel_id, offset in chunk.message_index_offsets.items():
            stream.seek(offset)
            index = next(StreamReader(stream, skip_magic=True).records)
            if isinstance(index, MessageIndex) and index.records:
                times = [log_time for log_time, _ in index.records]
                stats[channel_id].seen(min(times))
                stats[channel_id].seen(max(times))
    for channel_id, count in summary.statistics.channel_message_counts.items():
        stats[channel_id].count = count
    return list(stats.values())


def _stats_from_scan(stream: IO[bytes]) -> tuple[list[ChannelStats], bool]:
    stats: dict[int, ChannelStats] = {}
    scan = _Scan(stream)
    for schema, channel, message in scan:
        if channel.id not in stats:
            stats[channel.id] = _channel_stats(schema, channel)
        stats[channel.id].count += 1
        stats[channel.id].seen(message.log_time)
    return list(stats.values()), scan.complete


class _Scan:
    """Every message front to back, stopping quietly where the file was cut off."""

    def __init__(self, stream: IO[bytes]) -> None:
        self._stream = stream
        self.complete = False

    def __iter__(self) -> Iterator[tuple[Schema | None, Channel, Message]]:
        self._stream.seek(0)
        try:
            yield from NonSeekingReader(self._stream).iter_messages(log_time_order=False)
        except _DAMAGED:
            return
        self.complete = True


def messages_in_log_order(path: str | Path) -> Generator[tuple[str, int, bytes], None, None]:
    with _open(path) as stream:
        summary = _finished_summary(stream)
        if summary is not None and summary.chunk_indexes:
            for _, channel, message in SeekingReader(stream).iter_messages(log_time_order=True):
                yield channel.topic, message.log_time, message.data
            return
        # No index to merge chunks by: a cut-off file is read whole, then sorted.
        messages = [(channel.topic, message.log_time, message.data)
                    for _, channel, message in _Scan(stream)]
        yield from sorted(messages, key=lambda item: item[1])


def _channel_stats(schema: Schema | None, channel: Channel) -> ChannelStats:
    return ChannelStats(topic=channel.topic, schema=schema.name if schema else "",
                        schema_encoding=schema.encoding if schema else "",
                        message_encoding=channel.message_encoding)


def _report(path: Path, channels: list[ChannelStats], complete: bool) -> dict[str, Any]:
    channels = sorted((c for c in channels if c.count), key=lambda c: c.topic)
    firsts = [c.first_log_time_ns for c in channels if c.first_log_time_ns is not None]
    lasts = [c.last_log_time_ns for c in channels if c.last_log_time_ns is not None]
    start_ns, end_ns = (min(firsts), max(lasts)) if firsts and lasts else (None, None)
    duration_s = (end_ns - start_ns) / 1e9 if start_ns is not None and end_ns is not None else 0.0
    return {
        "path": str(path),
        "channels": [vars(c).copy() for c in channels],
        "message_count": sum(c.count for c in channels),
        "duration_s": duration_s,
        "start_ns": start_ns,
        "end_ns": end_ns,
        "complete": complete,
    }
