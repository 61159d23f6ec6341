"""The sim loop's helpers: pacing without drift, sim-time schedules, work handed to the loop."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from services.sim.inbox import Inbox, InboxClosed
from services.sim.pacing import Every, Pacer
from tests.clocks import FakeClock


def test_pacer_keeps_deadlines_from_the_start() -> None:
    clock = FakeClock()
    pacer = Pacer(5.0, clock=clock)
    assert pacer.delay(1.0) == pytest.approx(0.2)
    clock.now += 0.25  # slept late once
    assert pacer.delay(1.0) == 0.0
    assert pacer.delay(2.0) == pytest.approx(0.15)  # the lateness is not carried forward
    clock.now += 0.15
    assert pacer.achieved_factor(2.0) == pytest.approx(5.0)


def test_pacer_restarts_after_a_long_stall_and_runs_flat_out_at_zero() -> None:
    clock = FakeClock()
    pacer = Pacer(2.0, max_lag_s=0.5, clock=clock)
    clock.now += 10.0
    assert pacer.delay(1.0) == 0.0 and pacer.resyncs == 1
    assert pacer.delay(2.0) == pytest.approx(0.5)
    assert Pacer(0.0, clock=clock).delay(1e6, busy=True) == 0.0


def test_unpaced_the_pacer_runs_flat_out_while_busy_and_at_the_idle_factor_else() -> None:
    clock = FakeClock()
    pacer = Pacer(0.0, clock=clock, idle_factor=1.0)
    for step in range(1, 1001):  # 10 sim s of motion in no wall time
        assert pacer.delay(step * 0.01, busy=True) == 0.0
    # idle from sim 10 s: paced at 1x from there, not from the start
    assert pacer.delay(10.0) == 0.0
    assert pacer.delay(10.5) == pytest.approx(0.5)
    clock.now += 0.5
    assert pacer.delay(10.5) == pytest.approx(0.0)
    assert pacer.delay(10.5, busy=True) == 0.0  # moving again: at once
    assert Pacer(5.0, clock=clock).delay(1.0, busy=True) == pytest.approx(0.2)  # paced: always


def test_pacer_goes_on_from_a_restored_sim_time() -> None:
    clock = FakeClock()
    pacer = Pacer(5.0, clock=clock, sim_start=1000.0)  # a simulator that resumed at 1000 s
    assert pacer.delay(1000.0) == 0.0
    assert pacer.delay(1001.0) == pytest.approx(0.2)  # not 200 s
    clock.now += 0.2
    assert pacer.achieved_factor(1001.0) == pytest.approx(5.0)


def test_every_fires_once_per_period() -> None:
    every = Every(0.04)
    fired = [t for t in (i * 0.01 for i in range(101)) if every.due(t)]
    assert len(fired) == 26 and fired[:3] == pytest.approx([0.0, 0.04, 0.08])


def test_inbox_runs_work_on_the_loop_thread() -> None:
    inbox = Inbox()
    ran_on: list[str] = []
    stop = threading.Event()

    def loop() -> None:
        while not stop.is_set():
            inbox.run_pending()
            stop.wait(0.001)

    thread = threading.Thread(target=loop, name="loop")
    thread.start()
    try:
        assert inbox.call(lambda: (ran_on.append(threading.current_thread().name), 42)[1],
                          timeout=2.0) == 42
        with pytest.raises(ZeroDivisionError):
            inbox.call(lambda: 1 / 0, timeout=2.0)
    finally:
        stop.set()
        thread.join()
    assert ran_on == ["loop"]


def test_closed_inbox_fails_waiting_callers() -> None:
    inbox = Inbox()
    errors: list[Exception] = []

    def caller() -> None:
        try:
            inbox.call(lambda: None, timeout=5.0)
        except InboxClosed as exc:
            errors.append(exc)

    thread = threading.Thread(target=caller)
    thread.start()
    while inbox._queue.empty():
        threading.Event().wait(0.001)
    inbox.close()
    thread.join(2.0)
    assert errors and not thread.is_alive()
    with pytest.raises(InboxClosed):
        inbox.call(lambda: None, timeout=1.0)


def test_a_signal_whose_handler_outlasts_the_wait_does_not_stall_the_loop() -> None:
    """A SIGINT's handler (a log line on a busy machine) may end after the loop's short wait
    was due: the wait still ends (with 3.11's SimpleQueue it never did, until work came)."""
    inbox = Inbox()
    previous = signal.signal(signal.SIGUSR1, lambda *_: time.sleep(0.1))
    rescue = threading.Timer(2.0, lambda: inbox.post(lambda: None))  # ends a stalled wait
    try:
        threading.Timer(0.02, lambda: os.kill(os.getpid(), signal.SIGUSR1)).start()
        rescue.start()
        started = time.monotonic()
        inbox.run_pending(wait_s=0.05)
        waited = time.monotonic() - started
    finally:
        rescue.cancel()
        signal.signal(signal.SIGUSR1, previous)
    assert waited < 1.0, waited
