"""The restart policy, decided without processes."""

from __future__ import annotations

import pytest

from deploy.fleet import Fleet, ServiceSpec
from deploy.policy import MAX_BACKOFF_S, RestartHistory, Verdict, judge_exit
from deploy.supervisor import Supervisor
from tests.clocks import FakeClock

KILLED = -9


@pytest.mark.parametrize(("policy", "code", "state"), [
    ("on-failure", 0, "stopped"),
    ("on-failure", 1, "restarting"),
    ("on-failure", KILLED, "restarting"),
    ("always", 0, "restarting"),
    ("always", 3, "restarting"),
    ("never", 0, "stopped"),
    ("never", KILLED, "failed"),
])
def test_policy_decides_whether_to_restart(policy: str, code: int, state: str) -> None:
    assert judge_exit(ServiceSpec(module="m", restart=policy), code, 0).state == state


def test_backoff_doubles_then_caps() -> None:
    spec = ServiceSpec(module="m", backoff_s=0.5, max_restarts=100)
    delays = [judge_exit(spec, 1, n).delay_s for n in range(8)]
    assert delays[:4] == [0.5, 1.0, 2.0, 4.0]
    assert delays[-1] == MAX_BACKOFF_S


def test_too_many_recent_restarts_fail_the_service() -> None:
    spec = ServiceSpec(module="m", restart="always", max_restarts=2)
    assert judge_exit(spec, 1, 1).state == "restarting"
    assert judge_exit(spec, 1, 2) == Verdict("failed")
    assert judge_exit(ServiceSpec(module="m", max_restarts=0), 1, 0) == Verdict("failed")


def test_overrides_for_unknown_services_are_refused() -> None:
    fleet = Fleet.model_validate({"services": {"a": {"module": "m"}}})
    with pytest.raises(ValueError, match="not in the fleet: \\['b'\\]"):
        Supervisor(fleet, overrides={"b": {"world": "x.json"}})


def test_status_before_start_shows_every_enabled_service_stopped() -> None:
    fleet = Fleet.model_validate({"robot": "r", "services": {
        "a": {"module": "m"}, "b": {"module": "m", "enabled": False}, "c": {"module": "m"}}})
    status = Supervisor(fleet).status()
    assert status.robot == "r" and status.header.source == "supervisor"
    assert [(s.name, s.state, s.pid, s.alive) for s in status.services] == [
        ("a", "stopped", None, False), ("c", "stopped", None, False)]


def test_a_stopped_supervisor_does_not_start_again() -> None:
    supervisor = Supervisor(Fleet.model_validate({"services": {"a": {"module": "m"}}}))
    supervisor.stop()
    supervisor.stop()
    with pytest.raises(RuntimeError, match="only once"):
        supervisor.start()


def test_restart_delays_double_from_half_a_second() -> None:
    clock = FakeClock()
    history = RestartHistory(ServiceSpec(module="m", restart="always", backoff_s=0.5,
                                         max_restarts=5, restart_window_s=60.0), clock)
    delays = []
    for _ in range(3):
        verdict = history.on_exit(1)
        delays.append(history.restart_at - clock.now)
        assert verdict == Verdict("restarting", delays[-1])
        assert not history.due()
        clock.now += delays[-1] - 0.01
        assert not history.due()
        clock.now += 0.01
        assert history.due()
    assert delays == [0.5, 1.0, 2.0]


def test_restarts_age_out_of_the_window_and_the_limit_fails_the_service() -> None:
    clock = FakeClock()
    spec = ServiceSpec(module="m", restart="always", backoff_s=0.5, max_restarts=3,
                       restart_window_s=10.0)
    history = RestartHistory(spec, clock)
    for t in (0.0, 4.0, 8.0):  # three restarts within 10 s
        clock.now = 100.0 + t
        assert history.on_exit(1).state == "restarting"
    clock.now = 109.0
    assert history.on_exit(1) == Verdict("failed")  # a fourth within the window
    clock.now = 110.5  # the first restart (at 100) has left the window, two remain
    assert history.on_exit(1) == Verdict("restarting", 2.0)
    clock.now = 130.0  # all have aged out: the backoff starts over
    assert history.on_exit(1) == Verdict("restarting", 0.5)


def test_the_supervisor_restarts_a_crashed_service_only_once_its_backoff_has_passed(
        monkeypatch: pytest.MonkeyPatch) -> None:
    clock = FakeClock()
    fleet = Fleet.model_validate({"services": {"a": {"module": "m", "restart": "on-failure",
                                                     "backoff_s": 0.5}}})
    supervisor = Supervisor(fleet, clock=clock)
    spawned: list[float] = []
    monkeypatch.setattr(supervisor, "_spawn", lambda child: spawned.append(clock.now))
    child = supervisor._by_name["a"]
    child.supervised = True
    supervisor._on_exit(child, 1)
    assert child.state == "restarting"
    clock.now += 0.4
    supervisor._check(child)
    assert spawned == []
    clock.now += 0.1
    supervisor._check(child)
    assert spawned == [clock.now] and child.restarts == 1


def test_a_fresh_history_has_no_backoff_pending_and_a_clean_exit_is_not_restarted() -> None:
    clock = FakeClock(now=0.5)
    history = RestartHistory(ServiceSpec(module="m", restart="on-failure"), clock)
    assert history.due()
    assert history.on_exit(0) == Verdict("stopped")


def test_a_restart_exactly_one_window_ago_still_counts() -> None:
    clock = FakeClock()
    spec = ServiceSpec(module="m", restart="always", backoff_s=0.5, max_restarts=1,
                       restart_window_s=10.0)
    history = RestartHistory(spec, clock)
    assert history.on_exit(1).state == "restarting"
    clock.now += 10.0  # the window is inclusive: "within restart_window_s"
    assert history.on_exit(1) == Verdict("failed")
