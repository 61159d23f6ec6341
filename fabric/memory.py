"""An in-process Transport with the same behaviour as Zenoh's, for unit tests without a network.

Queries are threaded as ZenohTransport threads them: each queryable answers on its own worker,
one query at a time, and a querier waits at most its timeout. So a handler that waits on its own
key, or on a handler that waits on it, deadlocks until the timeout here exactly as over Zenoh.
Samples and liveliness changes are still delivered on the caller's thread, unlike Zenoh's.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from fabric.transport import (
    LivelinessCallback,
    QueryHandler,
    Reply,
    SampleCallback,
    timeout_reply,
)

log = logging.getLogger(__name__)


def key_matches(pattern: str, key: str) -> bool:
    """Zenoh's `*` (one chunk) and `**` (any number of chunks), enough for the fabric's keys."""
    return _match(pattern.split("/"), key.split("/"))


def _match(pat: list[str], key: list[str]) -> bool:
    if not pat:
        return not key
    if pat[0] == "**":
        return any(_match(pat[1:], key[i:]) for i in range(len(key) + 1))
    if not key:
        return False
    return (pat[0] == "*" or pat[0] == key[0]) and _match(pat[1:], key[1:])


def _nothing() -> None:
    """What closing most declarations does beyond leaving the bus."""


@dataclass
class _Handle:
    registry: list
    item: object
    lock: threading.Lock
    on_close: Callable[[], None] = _nothing
    closed: bool = False

    def close(self) -> None:
        """Leave the bus; closing twice (a Node, then its transport) does nothing more."""
        with self.lock:
            if self.closed:
                return
            self.closed = True
            self.registry.remove(self.item)
        self.on_close()


class _Replies:
    """One query's replies, gathered until every queryable has answered or the querier gives up;
    a reply after that is dropped, as Zenoh drops replies that come after a query's timeout."""

    def __init__(self, expected: int) -> None:
        self._done = threading.Condition()
        self._replies: list[Reply] = []
        self._expected = expected
        self._open = True

    def add(self, reply: Reply | None) -> None:
        """One queryable is done with the query: None when it was closed before answering."""
        with self._done:
            if not self._open:
                return
            if reply is not None:
                self._replies.append(reply)
            self._expected -= 1
            self._done.notify()

    def wait(self, timeout: float) -> tuple[list[Reply], bool]:
        """The replies in time, and whether every queryable answered."""
        with self._done:
            complete = self._done.wait_for(lambda: self._expected == 0, timeout)
            self._open = False
            return list(self._replies), complete


@dataclass(frozen=True)
class _Query:
    key: str
    payload: bytes
    replies: _Replies


class _Queryable:
    """A queryable and its worker thread, which answers its queries one at a time, in order, as
    ZenohTransport's worker does: never on the querier's thread."""

    def __init__(self, key: str, handler: QueryHandler,
                 after_reply: Callable[[], None] | None) -> None:
        self.key, self._handler, self._after_reply = key, handler, after_reply
        self._inbox: queue.SimpleQueue[_Query | None] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=f"memory-query:{key}",
                                        daemon=True)
        self._thread.start()

    def submit(self, query: _Query) -> None:
        with self._lock:
            if not self._closed:
                self._inbox.put(query)
                return
        query.replies.add(None)

    def stop(self) -> None:
        """End the worker once its current query is done; queries still queued get no reply,
        like those a Zenoh queryable drops when it is undeclared. Never joins: the handler
        itself may be the one closing."""
        with self._lock:
            self._closed = True
            self._inbox.put(None)

    def _run(self) -> None:
        while (query := self._inbox.get()) is not None:
            if self._closed:
                query.replies.add(None)
                continue
            try:
                self._serve(query)
            except Exception:  # one failed after_reply must not silence the key for good
                log.exception("answering a query on %s failed", self.key)

    def _serve(self, query: _Query) -> None:
        reply = self._answer(query)
        query.replies.add(reply)
        if reply.ok and self._after_reply is not None:
            self._after_reply()

    def _answer(self, query: _Query) -> Reply:
        """The handler's reply; an error one carries the query's key, as Zenoh's replies do."""
        try:
            reply = self._handler(query.key, query.payload)
        except Exception as exc:
            log.exception("query handler on %s failed", query.key)
            return Reply(query.key, f"internal error: {exc}".encode(), ok=False)
        return reply if reply.ok else Reply(query.key, reply.payload, ok=False)


@dataclass
class MemoryBus:
    """What several MemoryTransports share: the in-process stand-in for a Zenoh network."""

    subscribers: list[tuple[str, SampleCallback]] = field(default_factory=list)
    queryables: list[_Queryable] = field(default_factory=list)
    tokens: list[str] = field(default_factory=list)
    watchers: list[tuple[str, LivelinessCallback]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)


class MemoryTransport:
    def __init__(self, bus: MemoryBus | None = None) -> None:
        self.bus = bus or MemoryBus()
        self._declared: list[_Handle] = []

    def publish(self, key: str, payload: bytes, express: bool = True) -> None:
        with self.bus.lock:
            targets = [cb for pat, cb in self.bus.subscribers if key_matches(pat, key)]
        for callback in targets:
            try:
                callback(key, payload)
            except Exception:  # as Zenoh does: a subscriber's bug is not the publisher's
                log.exception("subscriber on %s failed", key)

    def subscribe(self, key: str, callback: SampleCallback) -> _Handle:
        return self._register(self.bus.subscribers, (key, callback))

    def serve(self, key: str, handler: QueryHandler,
              after_reply: Callable[[], None] | None = None) -> _Handle:
        """Answer queries on `key` on a worker of its own; `after_reply` runs there once an ok
        reply is in the querier's hands."""
        queryable = _Queryable(key, handler, after_reply)
        return self._register(self.bus.queryables, queryable, queryable.stop)

    def query(self, key: str, payload: bytes, timeout: float) -> list[Reply]:
        """What ZenohTransport.query returns: the replies in time, then a Timeout error reply if
        some queryable had not answered by then; no queryable, no reply at once."""
        with self.bus.lock:
            targets = [q for q in self.bus.queryables if key_matches(key, q.key)]
        replies = _Replies(len(targets))
        for queryable in targets:
            queryable.submit(_Query(key, payload, replies))
        arrived, complete = replies.wait(timeout)
        return arrived if complete else [*arrived, timeout_reply(key)]

    def declare_token(self, key: str) -> _Handle:
        handle = self._register(self.bus.tokens, key, lambda: self._notify(key, False))
        self._notify(key, True)
        return handle

    def watch_liveliness(self, key: str, callback: LivelinessCallback) -> _Handle:
        with self.bus.lock:
            alive = [t for t in self.bus.tokens if key_matches(key, t)]
        for token in alive:
            callback(token, True)
        return self._register(self.bus.watchers, (key, callback))

    def close(self) -> None:
        """Undeclare all this transport declared, as closing a Zenoh session does: its tokens
        go (watchers hear so), its queryables' workers stop."""
        with self.bus.lock:
            declared, self._declared = self._declared, []
        for handle in reversed(declared):
            handle.close()

    def _notify(self, token: str, alive: bool) -> None:
        with self.bus.lock:
            targets = [cb for pat, cb in self.bus.watchers if key_matches(pat, token)]
        for callback in targets:
            callback(token, alive)

    def _register(self, registry: list, item: object,
                  on_close: Callable[[], None] = _nothing) -> _Handle:
        handle = _Handle(registry, item, self.bus.lock, on_close)
        with self.bus.lock:
            registry.append(item)
            self._declared.append(handle)
        return handle
