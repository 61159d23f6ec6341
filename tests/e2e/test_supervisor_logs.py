"""A service's log does not grow without limit: the supervisor rotates it while the service runs
(issue 10 item 12)."""

from __future__ import annotations

import pytest

from deploy import logs
from deploy.supervisor import Supervisor
from fabric.config import loopback
from tests.conftest import free_port
from tests.e2e.fleet_helpers import heartbeat_fleet, processes_mentioning
from tests.waiting import wait_for

pytestmark = pytest.mark.e2e

LIMIT = 20_000


def test_a_chatty_service_log_is_rotated_while_it_runs(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(logs, "MAX_LOG_BYTES", LIMIT)
    endpoint = loopback(free_port())
    fleet = heartbeat_fleet(endpoint, chatty={"config": {"rate_hz": 100, "chatter": 500}})
    supervisor = Supervisor(fleet, run_dir=tmp_path, log_dir=tmp_path / "logs")
    log = supervisor.log_path("chatty")
    try:
        supervisor.start()
        oldest = log.with_name(f"{log.name}.{logs.MAX_LOG_BACKUPS}")
        wait_for(oldest.exists, timeout=30, what="three rotations")
        wait_for(lambda: _newer(log.with_name(f"{log.name}.1"), oldest), timeout=30,
                 what="a fourth rotation")
    finally:
        supervisor.stop()
    assert processes_mentioning(endpoint) == []
    backups = sorted(p.name for p in log.parent.iterdir() if p.name.startswith("chatty.log."))
    assert backups == [f"chatty.log.{i}" for i in range(1, logs.MAX_LOG_BACKUPS + 1)]
    # the service writes ~50 kB/s and the monitor looks every 0.1 s: the live file stays small
    assert log.stat().st_size < 3 * LIMIT
    assert "\0" not in log.read_text()  # appended at the new end, not at the old offset
    assert "beat " in log.with_name("chatty.log.1").read_text()


def _newer(a, b) -> bool:
    """a modified after b; False while a rotation has one of them moved away."""
    try:
        return a.stat().st_mtime > b.stat().st_mtime
    except FileNotFoundError:
        return False
