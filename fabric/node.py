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
from schemas.failure import FailureCode
from schemas.keys import Keys
from schemas.text import shorten

log = logging.getLogger(__name__)

M = TypeVar("M", bound=BaseModel)
R = TypeVar("R", bound=BaseModel)


class CodedError(Exception):
    """A failure whose code (for programs to match) travels beside its text (for people)."""

    def __init__(self, text: str, code: FailureCode | None = None) -> None:
        super().__init__(text)
        self.code = code


class Rejected(CodedError):
    """Raised by a query handler to answer with an error reply that carries this reason and
    code."""


class RequestError(CodedError, RuntimeError):
    """A request got an error reply, or none in time; `code` says which, where it is known."""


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

    def publish(self, key: str, model: type[M], *, express: bool = True, **fields: Any) -> M:
        """`express=False` for a message nobody waits for (transport.publish)."""
        message = model(header=self.header(key), **fields)
        self.transport.publish(key, encode(message), express)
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
                return self._error(key, str(exc), FailureCode.BAD_REQUEST)
            except Rejected as exc:
                return self._error(key, str(exc), exc.code)

        return self._keep(self.transport.serve(key, on_query, after_reply))

    def request(self, key: str, request: BaseModel, model: type[R], timeout: float = 5.0) -> R:
        replies = self.transport.query(key, encode(request), timeout)
        if not replies:
            raise RequestError(f"{key}: no reply within {timeout:.1f} s", FailureCode.NO_REPLY)
        # Zenoh may list its Timeout error before a good reply from another queryable
        reply = next((r for r in replies if r.ok), replies[0])
        if not reply.ok:
            raise RequestError(f"{key}: {error_text(reply.payload)}", error_code(reply))
        try:
            return decode(model, reply.payload)
        except DecodeError as exc:
            raise RequestError(f"{key}: bad reply: {exc}", FailureCode.BAD_REPLY) from exc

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

    def _error(self, key: str, text: str, code: FailureCode | None) -> Reply:
        error = shorten(text, MAX_ERROR_CHARS)
        return Reply(key, encode(ErrorReply(error=error, key=key, code=code)), ok=False)


# What an error reply or a goal's rejection quotes stays small whatever the request held.
MAX_ERROR_CHARS = 2000


def error_text(payload: bytes) -> str:
    try:
        return decode(ErrorReply, payload).error
    except DecodeError:
        return payload.decode(errors="replace")


def error_code(reply: Reply) -> FailureCode | None:
    """Why an error reply failed: the transport's own code (a timeout), else the ErrorReply's."""
    if reply.code is not None:
        return reply.code
    try:
        return decode(ErrorReply, reply.payload).code
    except DecodeError:
        return None
