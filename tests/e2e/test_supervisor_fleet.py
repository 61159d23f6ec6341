"""The supervisor in this process, running real heartbeat services as child processes."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator

import pytest

from deploy.access import CLI_USER, find_credentials
from deploy.client import SupervisorUnreachable, query_status, request_shutdown
from deploy.supervisor import FleetStartError, Supervisor
from fabric.config import loopback, zenoh_config
from fabric.transport import ZenohTransport
from tests.conftest import free_port
from tests.e2e.fleet_helpers import (
    ROBOT,
    heartbeat_fleet,
    processes_mentioning,
    running,
    service,
)
from tests.waiting import wait_for

pytestmark = pytest.mark.e2e


@pytest.fixture
def endpoint() -> str:
    return loopback(free_port())


@pytest.fixture
def supervisors(endpoint: str, tmp_path) -> Iterator:
    """Factory for supervisors on `endpoint`; every one is stopped, and no child may outlive it."""
    made: list[Supervisor] = []

    def make(overrides: dict | None = None, **services: dict) -> Supervisor:
        supervisor = Supervisor(heartbeat_fleet(endpoint, **services), overrides=overrides,
                                run_dir=tmp_path)
        made.append(supervisor)
        return supervisor

    yield make
    for supervisor in made:
        supervisor.stop()
    assert processes_mentioning(endpoint) == []


def test_fleet_starts_in_order_and_reports_alive_services(supervisors, endpoint, tmp_path) -> None:
    supervisor = supervisors(overrides={"b": {"rate_hz": 25}}, a={}, b={"config": {"rate_hz": 5}})
    seconds = supervisor.start()
    status = supervisor.status()
    assert [(s.name, s.state, s.alive, s.restarts) for s in status.services] == [
        ("a", "alive", True, 0), ("b", "alive", True, 0)]
    assert all(s.pid and running(s.pid) for s in status.services)
    assert 0 < seconds < 20

    remote = query_status(endpoint, ROBOT, credentials=supervisor.credentials(CLI_USER))
    assert [(s.name, s.pid) for s in remote.services] == [(s.name, s.pid) for s in status.services]
    assert '"rate_hz":25.0' in (tmp_path / "logs" / "b.log").read_text()


def test_status_query_with_a_bad_body_gets_an_error_reply(supervisors, endpoint) -> None:
    supervisor = supervisors(a={})
    supervisor.start()
    client = ZenohTransport(zenoh_config(connect=[endpoint],
                                         credentials=supervisor.credentials(CLI_USER)))
    try:
        for body in (b"[1, 2]", b'{"verbose": true}', b"\xff"):
            replies = client.query(supervisor.keys.fleet_status, body, timeout=2.0)
            assert len(replies) == 1 and not replies[0].ok
            assert b"FleetRequest" in replies[0].payload
        for body in (b"", b"{}"):
            assert client.query(supervisor.keys.fleet_status, body, timeout=2.0)[0].ok
    finally:
        client.close()


def test_killed_service_is_restarted_with_a_new_pid(supervisors) -> None:
    supervisor = supervisors(a={"restart": "on-failure"}, b={})
    supervisor.start()
    before = service(supervisor.status(), "a")
    killed_at = time.monotonic()
    os.kill(before.pid, signal.SIGKILL)
    after = wait_for(lambda: _alive_with_new_pid(supervisor, "a", before.pid), 5.0,
                     "a alive again with a new pid")
    latency = time.monotonic() - killed_at
    assert after.restarts == 1 and running(after.pid)
    assert service(supervisor.status(), "b").restarts == 0
    # not before its first backoff (0.5 s by default), and well within 5 s
    assert supervisor.fleet.services["a"].backoff_s <= latency < 5.0, latency


def test_service_that_keeps_crashing_ends_failed(supervisors) -> None:
    supervisor = supervisors(steady={}, crashy={"restart": "always", "max_restarts": 2,
                                                "backoff_s": 0.05,
                                                "config": {"crash_after_s": 0.2}})
    supervisor.start()
    failed = wait_for(lambda: _in_state(supervisor, "crashy", "failed"), 20.0, "crashy failed")
    assert failed.restarts == 2 and failed.pid is None and not failed.alive
    assert service(supervisor.status(), "steady").state == "alive"


def test_shutdown_request_stops_every_child(supervisors, endpoint) -> None:
    supervisor = supervisors(a={}, b={})
    supervisor.start()
    pids = [s.pid for s in supervisor.status().services]
    cli = supervisor.credentials(CLI_USER)
    reply = request_shutdown(endpoint, ROBOT, timeout=20.0, credentials=cli)
    assert [s.state for s in reply.services] == ["stopped", "stopped"]
    assert supervisor.wait(timeout=5.0)
    assert not any(running(pid) for pid in pids)
    supervisor.stop()
    with pytest.raises(SupervisorUnreachable, match="is the fleet up"):
        query_status(endpoint, ROBOT, timeout=1.0, credentials=cli)


def test_service_that_exits_at_start_fails_the_start_naming_its_log(supervisors) -> None:
    supervisor = supervisors(a={}, bad={"config": {"bogus": 1}})
    with pytest.raises(FleetStartError, match=r"bad exited with code 2 .*bad\.log"):
        supervisor.start()
    assert [s.state for s in supervisor.status().services] == ["stopped", "stopped"]


def test_service_that_never_announces_times_out(supervisors) -> None:
    supervisor = supervisors(slow={"start_timeout_s": 1.0, "config": {"announce_delay_s": 30}})
    with pytest.raises(FleetStartError, match=r"slow was not alive within 1 s.*slow\.log"):
        supervisor.start()


def test_second_fleet_on_a_busy_endpoint_is_refused(supervisors, endpoint, tmp_path) -> None:
    first = supervisors(a={})
    first.start()
    with pytest.raises(FleetStartError, match="another fleet"):
        supervisors(b={}).start()
    # the refused start neither replaced nor removed the running fleet's credentials
    cli = find_credentials(tmp_path, endpoint, CLI_USER)
    assert cli == first.credentials(CLI_USER)
    assert [s.name for s in query_status(endpoint, ROBOT, credentials=cli).services] == ["a"]


def _alive_with_new_pid(supervisor: Supervisor, name: str, old_pid: int):
    state = service(supervisor.status(), name)
    return state if state.state == "alive" and state.pid not in (None, old_pid) else None


def _in_state(supervisor: Supervisor, name: str, wanted: str):
    state = service(supervisor.status(), name)
    return state if state.state == wanted else None
