"""An in-process Transport with the same behaviour as Zenoh's, for unit tests without a network."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from fabric.transport import LivelinessCallback, QueryHandler, Reply, SampleCallback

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


@dataclass
class _Handle:
    registry: list
    item: object
    lock: threading.Lock

    def close(self) -> None:
        with self.lock:
            if self.item in self.registry:
                self.registry.remove(self.item)


@dataclass
class MemoryBus:
    """What several MemoryTransports share: the in-process stand-in for a Zenoh network."""

    subscribers: list[tuple[str, SampleCallback]] = field(default_factory=list)
    queryables: list[tuple[str, QueryHandler]] = field(default_factory=list)
    tokens: list[str] = field(default_factory=list)
    watchers: list[tuple[str, LivelinessCallback]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)


class MemoryTransport:
    def __init__(self, bus: MemoryBus | None = None) -> None:
        self.bus = bus or MemoryBus()

    def publish(self, key: str, payload: bytes) -> None:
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
        def answer(served_key: str, payload: bytes) -> Reply:
            reply = handler(served_key, payload)
            if reply.ok and after_reply is not None:
                # In-process there is no send to wait for; run it after the caller has the reply.
                threading.Timer(0, after_reply).start()
            return reply

        return self._register(self.bus.queryables, (key, answer))

    def query(self, key: str, payload: bytes, timeout: float) -> list[Reply]:
        with self.bus.lock:
            targets = [(k, h) for k, h in self.bus.queryables if key_matches(key, k)]
        replies = []
        for served_key, handler in targets:
            try:
                replies.append(handler(served_key, payload))
            except Exception as exc:
                replies.append(Reply(served_key, f"internal error: {exc}".encode(), ok=False))
        return replies

    def declare_token(self, key: str) -> _Handle:
        handle = self._register(self.bus.tokens, key)
        self._notify(key, True)
        original = handle.close

        def close() -> None:
            original()
            self._notify(key, False)

        handle.close = close  # type: ignore[method-assign]
        return handle

    def watch_liveliness(self, key: str, callback: LivelinessCallback) -> _Handle:
        with self.bus.lock:
            alive = [t for t in self.bus.tokens if key_matches(key, t)]
        for token in alive:
            callback(token, True)
        return self._register(self.bus.watchers, (key, callback))

    def close(self) -> None:
        pass

    def _notify(self, token: str, alive: bool) -> None:
        with self.bus.lock:
            targets = [cb for pat, cb in self.bus.watchers if key_matches(pat, token)]
        for callback in targets:
            callback(token, alive)

    def _register(self, registry: list, item: object) -> _Handle:
        with self.bus.lock:
            registry.append(item)
        return _Handle(registry, item, self.bus.lock)
