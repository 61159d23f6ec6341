"""Work that other threads hand to the sim loop, which alone may touch PyBullet."""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import TypeVar

log = logging.getLogger(__name__)
T = TypeVar("T")


class InboxClosed(RuntimeError):
    pass


class Inbox:
    def __init__(self) -> None:
        # not a SimpleQueue: in CPython 3.11 its get(timeout) waits forever when a signal's
        # handler runs past the deadline (the rest of the wait goes negative, which means no
        # limit), and the loop's waits are milliseconds: a SIGINT hung the simulator so
        self._queue: queue.Queue[tuple[Callable[[], object], Future | None]] = queue.Queue()
        self._closed = False
        # Closing and handing in exclude each other: work queued after close() drained the
        # queue would otherwise wait for its whole timeout.
        self._lock = threading.Lock()

    def post(self, work: Callable[[], object]) -> None:
        """Run `work` on the loop's thread soon; nobody waits for it."""
        with self._lock:
            if not self._closed:
                self._queue.put((work, None))

    def call(self, work: Callable[[], T], timeout: float) -> T:
        """Run `work` on the loop's thread and return its result (or raise its exception)."""
        future: Future = Future()
        with self._lock:
            if self._closed:
                raise InboxClosed("the simulator is shutting down")
            self._queue.put((work, future))
        return future.result(timeout)

    def run_pending(self, wait_s: float = 0.0) -> bool:
        """Called by the loop: run everything handed in so far, first waiting up to `wait_s`
        for something to come; whether anything ran."""
        ran = False
        while True:
            try:
                work, future = (self._queue.get(timeout=wait_s) if wait_s > 0 and not ran
                                else self._queue.get_nowait())
            except queue.Empty:
                return ran
            self._run(work, future)
            ran = True

    def close(self) -> None:
        """Refuse new work and fail what is still waiting, so no caller waits for a timeout."""
        with self._lock:
            self._closed = True
        while True:
            try:
                _, future = self._queue.get_nowait()
            except queue.Empty:
                return
            if future is not None:
                future.set_exception(InboxClosed("the simulator is shutting down"))

    @staticmethod
    def _run(work: Callable[[], object], future: Future | None) -> None:
        if future is None:
            try:
                work()
            except Exception:
                log.exception("posted work failed")
            return
        if not future.set_running_or_notify_cancel():
            return
        try:
            future.set_result(work())
        except Exception as exc:
            future.set_exception(exc)
