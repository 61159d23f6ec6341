"""The in-memory transport threads queries as Zenoh does, so unit tests meet Zenoh's deadlocks.

What each test expects was seen with ZenohTransport on loopback (eclipse-zenoh 1.10.2): handlers
run on a worker per queryable, a querier waits at most its timeout, and a query that timed out
ends with an error reply whose payload is b"Timeout", after the replies that came in time; the
transport marks that reply with the code timeout, so that callers never compare its bytes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from fabric.memory import MemoryBus, MemoryTransport
from fabric.transport import Reply
from schemas.failure import FailureCode
from tests.waiting import wait_for

KEY = "orchard/r1/test/query"
TIMED_OUT = Reply(KEY, b"Timeout", ok=False, code=FailureCode.TIMEOUT)


@pytest.fixture
def transport() -> Iterator[MemoryTransport]:
    memory = MemoryTransport()
    yield memory
    memory.close()


def echo(key: str, payload: bytes) -> Reply:
    return Reply(key, payload, ok=True)


def blocked_until(release: threading.Event, key: str = KEY):
    """A handler that answers only once `release` is set (or after 2 s, so old code ends)."""
    def handler(_: str, payload: bytes) -> Reply:
        release.wait(2)
        return Reply(key, b"late", ok=True)
    return handler


def timed_query(transport: MemoryTransport, key: str, timeout: float) -> tuple[list[Reply], float]:
    start = time.monotonic()
    replies = transport.query(key, b"", timeout)
    return replies, time.monotonic() - start


def test_a_handler_slower_than_the_timeout_gives_a_timeout_error_in_time(transport) -> None:
    release = threading.Event()
    transport.serve(KEY, blocked_until(release))
    replies, elapsed = timed_query(transport, KEY, 0.2)
    release.set()
    assert replies == [TIMED_OUT]
    assert 0.2 <= elapsed < 1.0


def test_a_reply_after_the_timeout_is_dropped(transport) -> None:
    release = threading.Event()
    transport.serve(KEY, blocked_until(release))
    assert transport.query(KEY, b"", 0.1) == [TIMED_OUT]
    release.set()
    assert transport.query(KEY, b"", 2.0) == [Reply(KEY, b"late", ok=True)]  # one, not two


def test_queryables_answer_in_parallel_and_the_querier_keeps_what_came_in_time(transport) -> None:
    release = threading.Event()
    transport.serve("orchard/r1/test/slow", blocked_until(release, "orchard/r1/test/slow"))
    transport.serve("orchard/r1/test/fast", echo)
    replies, elapsed = timed_query(transport, "orchard/r1/test/*", 0.2)
    release.set()
    assert replies == [Reply("orchard/r1/test/*", b"", ok=True),
                       Reply("orchard/r1/test/*", b"Timeout", ok=False,
                             code=FailureCode.TIMEOUT)]
    assert elapsed < 1.0


def test_the_handler_and_after_reply_run_on_the_queryables_worker(transport) -> None:
    threads: dict[str, threading.Thread] = {}
    returned, after_done = threading.Event(), threading.Event()

    def handler(key: str, payload: bytes) -> Reply:
        threads["handler"] = threading.current_thread()
        return echo(key, payload)

    def after_reply() -> None:
        threads["after_reply"] = threading.current_thread()
        if returned.wait(2):  # the querier has its reply before after_reply goes on
            after_done.set()

    transport.serve(KEY, handler, after_reply)
    assert transport.query(KEY, b"x", 1.0) == [Reply(KEY, b"x", ok=True)]
    returned.set()
    assert after_done.wait(2)
    assert threads["handler"] is not threading.current_thread()
    assert threads["after_reply"] is threads["handler"]


def test_a_handler_that_queries_its_own_key_times_out_instead_of_recursing(transport) -> None:
    inner: list[list[Reply]] = []

    def handler(key: str, payload: bytes) -> Reply:
        if payload == b"outer":
            inner.append(transport.query(KEY, b"inner", 0.2))
        return echo(key, payload)

    transport.serve(KEY, handler)
    assert transport.query(KEY, b"outer", 2.0) == [Reply(KEY, b"outer", ok=True)]
    assert inner == [[TIMED_OUT]]


def test_handlers_that_wait_on_each_other_deadlock_until_the_timeout(transport) -> None:
    first: dict[str, list[Reply]] = {}

    def asks(other: str, timeout: float):
        def handler(key: str, _: bytes) -> Reply:
            first.setdefault(key, transport.query(other, b"", timeout))
            return Reply(key, b"done", ok=True)
        return handler

    transport.serve("orchard/r1/test/a", asks("orchard/r1/test/b", 0.2))
    transport.serve("orchard/r1/test/b", asks("orchard/r1/test/a", 1.0))
    replies, elapsed = timed_query(transport, "orchard/r1/test/a", 2.0)
    assert replies == [Reply("orchard/r1/test/a", b"done", ok=True)]
    assert elapsed < 1.0
    assert first["orchard/r1/test/a"] == [Reply("orchard/r1/test/b", b"Timeout", ok=False,
                                                code=FailureCode.TIMEOUT)]


def test_a_raising_handler_gives_an_error_reply_and_keeps_serving(transport) -> None:
    def handler(key: str, payload: bytes) -> Reply:
        if payload == b"boom":
            raise ValueError("boom")
        return echo(key, payload)

    transport.serve(KEY, handler)
    assert transport.query(KEY, b"boom", 1.0) == [Reply(KEY, b"internal error: boom", ok=False)]
    assert transport.query(KEY, b"ok", 1.0) == [Reply(KEY, b"ok", ok=True)]


def test_closing_a_handle_stops_its_worker_thread(transport) -> None:
    before = set(threading.enumerate())
    handle = transport.serve(KEY, echo)
    (worker,) = set(threading.enumerate()) - before
    assert worker.is_alive()
    handle.close()
    worker.join(2)
    assert not worker.is_alive()
    assert threading.active_count() <= len(before)
    assert transport.query(KEY, b"", 1.0) == []


def test_closing_a_handle_drops_the_queries_still_queued(transport) -> None:
    """As an undeclared Zenoh queryable drops its queued queries: their queriers end at once."""
    release, inside = threading.Event(), threading.Event()

    def handler(_: str, payload: bytes) -> Reply:
        inside.set()
        release.wait(2)
        return Reply(KEY, b"late", ok=True)

    handle = transport.serve(KEY, handler)
    (queryable,) = transport.bus.queryables
    busy = threading.Thread(target=transport.query, args=(KEY, b"", 2.0))
    busy.start()
    assert inside.wait(2)  # the worker is now inside the handler
    queued: list[tuple[list[Reply], float]] = []
    waiting = threading.Thread(target=lambda: queued.append(timed_query(transport, KEY, 5.0)))
    waiting.start()
    wait_for(lambda: queryable._inbox.qsize() == 1, timeout=2, what="the second query queued")
    handle.close()
    release.set()
    waiting.join(5)
    busy.join(5)
    assert queued and queued[0][0] == [] and queued[0][1] < 2.0


def test_closing_the_transport_undeclares_everything_it_declared() -> None:
    bus = MemoryBus()
    closing, staying = MemoryTransport(bus), MemoryTransport(bus)
    changes: list[tuple[str, bool]] = []
    samples: list[bytes] = []
    staying.watch_liveliness("orchard/**", lambda token, alive: changes.append((token, alive)))
    closing.declare_token("orchard/r1/alive/x")
    closing.subscribe("orchard/r1/topic", lambda _, payload: samples.append(payload))
    before = set(threading.enumerate())
    closing.serve(KEY, echo)
    workers = set(threading.enumerate()) - before
    closing.close()
    staying.publish("orchard/r1/topic", b"after close")
    assert changes == [("orchard/r1/alive/x", True), ("orchard/r1/alive/x", False)]
    assert samples == []
    assert staying.query(KEY, b"", 1.0) == []
    for worker in workers:
        worker.join(2)
    assert workers and not any(worker.is_alive() for worker in workers)
    closing.close()  # a second close, as after Node.close, changes nothing
    assert len(changes) == 2
    staying.close()
