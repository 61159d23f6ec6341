"""A service's handle on the fabric: typed publish, subscribe, serve and request, with headers."""

from __future__ import annotations

import logging
import threading
from collections import defaultdict
from collections.abc import Callable
from typing import Any, TypeVar

from pydantic import BaseModel

from fabric.codec import DecodeError, decode, encode
from fabric.transport import Closeable, LivelinessCallback, Reply, Transport
from schemas.base import ErrorReply, Header, Time
from schemas.keys import Keys

log = logging.getLogger(__name__)

M = TypeVar("M", bound=BaseModel)
R = TypeVar("R", bound=BaseModel)


class Rejected(Exception):
    """Raised by a query handler to answer with an error reply that carries this reason."""


class RequestError(RuntimeError):
    """A request got an error reply, or none in time."""


class Node:
    def __init__(self, name: str, robot: str, transport: Transport) -> None:
        self.name = name
        self.keys = Keys(robot)
        self.transport = transport
        self.shutdown = threading.Event()
        self.bad_messages = 0
        self._sequences: defaultdict[str, int] = defaultdict(int)
        self._lock = threading.Lock()
        self._declared: list[Closeable] = []

    def header(self, key: str) -> Header:
        with self._lock:
            seq = self._sequences[key]
            self._sequences[key] = seq + 1
        return Header(stamp=Time.now(), source=self.name, sequence=seq)

    def publish(self, key: str, model: type[M], **fields: Any) -> M:
        message = model(header=self.header(key), **fields)
        self.transport.publish(key, encode(message))
        return message

    def subscribe(self, key: str, model: type[M], callback: Callable[[M], None]) -> Closeable:
        def on_payload(sample_key: str, payload: bytes) -> None:
            try:
                message = decode(model, payload)
            except DecodeError as exc:
                self._count_bad(sample_key, exc)
                return
            callback(message)

        return self._keep(self.transport.subscribe(key, on_payload))

    def serve(self, key: str, model: type[M], handler: Callable[[M], BaseModel],
              after_reply: Callable[[], None] | None = None) -> Closeable:
        """Answer queries on `key`; an empty body means the request model's defaults.
        `after_reply` runs once an ok reply has left."""
        def on_query(_: str, payload: bytes) -> Reply:
            try:
                request = decode(model, payload or b"{}")
                return Reply(key, encode(handler(request)), ok=True)
            except DecodeError as exc:
                self._count_bad(key, exc)
                return self._error(key, str(exc))
            except Rejected as exc:
                return self._error(key, str(exc))

        return self._keep(self.transport.serve(key, on_query, after_reply))

    def request(self, key: str, request: BaseModel, model: type[R], timeout: float = 5.0) -> R:
        replies = self.transport.query(key, encode(request), timeout)
        if not replies:
            raise RequestError(f"{key}: no reply within {timeout:.1f} s")
        # Zenoh may list its Timeout error before a good reply from another queryable
        reply = next((r for r in replies if r.ok), replies[0])
        if not reply.ok:
            raise RequestError(f"{key}: {error_text(reply.payload)}")
        try:
            return decode(model, reply.payload)
        except DecodeError as exc:
            raise RequestError(f"{key}: bad reply: {exc}") from exc

    def watch_liveliness(self, key: str, callback: LivelinessCallback) -> Closeable:
        """`callback(token, alive)` for every token under `key`, those alive now first; closed
        with the node."""
        return self._keep(self.transport.watch_liveliness(key, callback))

    def announce(self) -> None:
        """Declare this service alive with a liveliness token."""
        self._keep(self.transport.declare_token(self.keys.alive(self.name)))

    def close(self) -> None:
        self.shutdown.set()
        for item in reversed(self._declared):
            try:
                item.close()
            except Exception:
                log.debug("close failed", exc_info=True)
        self._declared.clear()

    def _keep(self, item: Closeable) -> Closeable:
        self._declared.append(item)
        return item

    def _count_bad(self, key: str, exc: Exception) -> None:
        self.bad_messages += 1
        log.warning("rejected a message on %s: %s", key, exc)

    def _error(self, key: str, text: str) -> Reply:
        return Reply(key, encode(ErrorReply(error=cap_text(text), key=key)), ok=False)


MAX_ERROR_CHARS = 2000


def cap_text(text: str, limit: int = MAX_ERROR_CHARS) -> str:
    """At most `limit` characters of `text`, saying how many were cut: what an error reply or a
    rejection quotes stays small whatever the request held."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters)"


def error_text(payload: bytes) -> str:
    try:
        return decode(ErrorReply, payload).error
    except DecodeError:
        return payload.decode(errors="replace")
