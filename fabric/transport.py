"""The seam between Orchard and Zenoh: bytes in, bytes out, small enough to fake in unit tests."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import zenoh

from schemas.failure import FailureCode

log = logging.getLogger(__name__)

MAX_CACHED_KEYS = 4096

# The error reply Zenoh's `get` ends with when a queryable has not answered by the timeout.
_ZENOH_TIMEOUT = b"Timeout"


@dataclass(frozen=True)
class Reply:
    key: str
    payload: bytes
    ok: bool
    code: FailureCode | None = None  # set by the transport for the errors it makes itself


def timeout_reply(key: str) -> Reply:
    """What a query gets from the transport when a queryable did not answer in time."""
    return Reply(key, _ZENOH_TIMEOUT, ok=False, code=FailureCode.TIMEOUT)


class Closeable(Protocol):
    def close(self) -> None: ...


SampleCallback = Callable[[str, bytes], None]
QueryHandler = Callable[[str, bytes], Reply]
LivelinessCallback = Callable[[str, bool], None]


class Transport(Protocol):
    def publish(self, key: str, payload: bytes, express: bool = True) -> None: ...

    def subscribe(self, key: str, callback: SampleCallback) -> Closeable: ...

    def serve(self, key: str, handler: QueryHandler,
              after_reply: Callable[[], None] | None = None) -> Closeable: ...

    def query(self, key: str, payload: bytes, timeout: float) -> list[Reply]: ...

    def declare_token(self, key: str) -> Closeable: ...

    def watch_liveliness(self, key: str, callback: LivelinessCallback) -> Closeable: ...

    def close(self) -> None: ...


class ZenohTransport:
    """A Transport over one Zenoh session. Query handlers run on a worker thread per queryable,
    never on Zenoh's own threads, so a slow handler (a camera render) blocks nobody else."""

    def __init__(self, config: zenoh.Config) -> None:
        self._session = zenoh.open(config)
        self._closed = False
        # a key parsed once: a put with a str key re-validates it, 60 us against 39 (measured)
        self._key_exprs: dict[str, zenoh.KeyExpr] = {}

    @property
    def session(self) -> zenoh.Session:
        return self._session

    def wait_for_router(self, timeout: float) -> bool:
        """True once this session is connected to a router, so publications have a route."""
        deadline = time.monotonic() + timeout
        while not list(self._session.info.routers_zid()):
            if time.monotonic() > deadline:
                return False
            time.sleep(0.02)
        return True

    def publish(self, key: str, payload: bytes, express: bool = True) -> None:
        """`express`: sent at once, not held to fill a batch (a follower's command waited for
        it). A message nobody waits for goes without: a fifth of the cost (10.6 us a put
        against 60, measured), and the next express message on the session takes it along,
        in order (one queue per priority)."""
        # BLOCK, not DROP: large payloads (images) were lost under DROP on loopback. A
        # declared publisher puts in half the time, but only where the router says someone
        # subscribes: behind the fleet's access control that failed a tour and the access
        # test (a subscriber to `orchard/**` was never told to the sim): session puts.
        key_expr = self._key_exprs.get(key)
        if key_expr is None:
            if len(self._key_exprs) >= MAX_CACHED_KEYS:  # a client of unbounded keys
                self._key_exprs.clear()
            key_expr = self._key_exprs[key] = zenoh.KeyExpr(key)
        self._session.put(key_expr, payload, congestion_control=zenoh.CongestionControl.BLOCK,
                          express=express)

    def subscribe(self, key: str, callback: SampleCallback) -> Closeable:
        def on_sample(sample: zenoh.Sample) -> None:
            try:
                callback(str(sample.key_expr), sample.payload.to_bytes())
            except Exception:  # a subscriber bug must not kill Zenoh's thread
                log.exception("subscriber on %s failed", key)

        return _Undeclare(self._session.declare_subscriber(key, on_sample))

    def serve(self, key: str, handler: QueryHandler,
              after_reply: Callable[[], None] | None = None) -> Closeable:
        """Answer queries on `key`; `after_reply` runs once an ok reply has left."""
        return _QueryWorker(self._session, key, handler, after_reply)

    def query(self, key: str, payload: bytes, timeout: float) -> list[Reply]:
        replies = []
        for reply in self._session.get(key, payload=payload, timeout=timeout):
            if reply.ok is not None:
                s = reply.ok
                replies.append(Reply(str(s.key_expr), s.payload.to_bytes(), ok=True))
            elif reply.err is not None:
                replies.append(_error_reply(key, reply.err.payload.to_bytes()))
        return replies

    def declare_token(self, key: str) -> Closeable:
        return _Undeclare(self._session.liveliness().declare_token(key))

    def watch_liveliness(self, key: str, callback: LivelinessCallback) -> Closeable:
        def on_sample(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

        return _Undeclare(
            self._session.liveliness().declare_subscriber(key, on_sample, history=True))

    def live_tokens(self, key: str, timeout: float = 1.0) -> list[str]:
        """The liveliness tokens alive now on `key` (a key expression), as the router knows them."""
        return [str(reply.ok.key_expr)
                for reply in self._session.liveliness().get(key, timeout=timeout)
                if reply.ok is not None]

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._session.close()


def _error_reply(key: str, payload: bytes) -> Reply:
    """An error reply; Zenoh's own Timeout (its payload, nothing else, says so) gets its code."""
    return timeout_reply(key) if payload == _ZENOH_TIMEOUT else Reply(key, payload, ok=False)


class _Undeclare:
    def __init__(self, entity: zenoh.Subscriber | zenoh.LivelinessToken) -> None:
        self._entity = entity

    def close(self) -> None:
        self._entity.undeclare()


class _QueryWorker:
    def __init__(self, session: zenoh.Session, key: str, handler: QueryHandler,
                 after_reply: Callable[[], None] | None) -> None:
        self._key, self._handler, self._after_reply = key, handler, after_reply
        self._queryable = session.declare_queryable(key, zenoh.handlers.FifoChannel(64))
        self._thread = threading.Thread(target=self._run, name=f"query:{key}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            for query in self._queryable:
                try:
                    with query:  # leaving it sends the reply and ends the caller's wait
                        answered = self._answer(query)
                    if answered and self._after_reply is not None:
                        self._after_reply()
                except Exception:  # one failed reply must not silence the key for good
                    log.exception("answering a query on %s failed", self._key)
        except Exception:  # the channel raises once the queryable is undeclared
            log.debug("queryable worker stopped", exc_info=True)

    def _answer(self, query: zenoh.Query) -> bool:
        payload = query.payload.to_bytes() if query.payload is not None else b""
        key = str(query.key_expr)
        try:
            reply = self._handler(key, payload)
        except Exception as exc:
            log.exception("query handler on %s failed", key)
            query.reply_err(f"internal error: {exc}".encode())
            return False
        if reply.ok:
            query.reply(reply.key, reply.payload)
        else:
            query.reply_err(reply.payload)
        return reply.ok

    def close(self) -> None:
        """Undeclare, then wait for the worker to leave Zenoh's channel: a daemon thread still
        blocked in Rust when the interpreter exits aborts the process ("FATAL: exception not
        rethrown"). A handler closing its own queryable cannot wait for itself."""
        self._queryable.undeclare()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
