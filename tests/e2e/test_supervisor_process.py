"""The supervisor as `orchard up` runs it: its own process, stopped with a signal."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from deploy.access import CLI_USER, auth_dir, find_credentials
from deploy.client import SupervisorUnreachable, query_status
from deploy.supervisor import PROJECT_ROOT
from fabric.config import loopback
from tests.conftest import free_port
from tests.e2e.fleet_helpers import ROBOT, processes_mentioning, running
from tests.waiting import wait_for

pytestmark = pytest.mark.e2e

LAUNCHER = """
import logging, sys
from deploy.fleet import load_fleet
from deploy.supervisor import Supervisor, run_fleet
logging.basicConfig(level="INFO")
fleet_file, endpoint, run_dir = sys.argv[1:]
sys.exit(run_fleet(Supervisor(load_fleet(fleet_file), endpoint=endpoint, run_dir=run_dir)))
"""

FLEET = """
robot = "{robot}"
[services.first]
module = "tests.fleet_services.heartbeat"
config = {{ name = "first" }}
[services.second]
module = "tests.fleet_services.heartbeat"
config = {{ name = "second" }}
"""


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signal_to_the_supervisor_stops_every_child(tmp_path, signum: int) -> None:
    endpoint = loopback(free_port())
    fleet_file = tmp_path / "fleet.toml"
    fleet_file.write_text(FLEET.format(robot=ROBOT))
    supervisor = subprocess.Popen(
        [sys.executable, "-c", LAUNCHER, str(fleet_file), endpoint, str(tmp_path)],
        cwd=PROJECT_ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        status = wait_for(lambda: _all_alive(endpoint, tmp_path), 20.0, "both heartbeats alive")
        pids = [s.pid for s in status.services]
        supervisor.send_signal(signum)
        output, _ = supervisor.communicate(timeout=20)
    finally:
        if supervisor.poll() is None:
            supervisor.kill()
            supervisor.wait()
    assert supervisor.returncode == 0, output
    assert "stopping first" in output and output.index("stopping second") < output.index(
        "stopping first")
    assert not any(running(pid) for pid in pids)
    assert processes_mentioning(endpoint) == []
    assert not auth_dir(tmp_path, endpoint).exists(), "the credentials outlived the fleet"


def _all_alive(endpoint: str, run_dir):
    """The status once both heartbeats are alive, asked with the CLI's credentials from the
    supervisor's run directory (written once its router is up)."""
    credentials = find_credentials(run_dir, endpoint, CLI_USER)
    if credentials is None:
        return None
    try:
        status = query_status(endpoint, ROBOT, timeout=0.5, credentials=credentials)
    except SupervisorUnreachable:
        return None
    return status if all(s.state == "alive" for s in status.services) else None


def test_children_stop_when_the_supervisor_is_killed(tmp_path) -> None:
    endpoint = loopback(free_port())
    fleet_file = tmp_path / "fleet.toml"
    fleet_file.write_text(FLEET.format(robot=ROBOT))
    supervisor = subprocess.Popen(
        [sys.executable, "-c", LAUNCHER, str(fleet_file), endpoint, str(tmp_path)],
        cwd=PROJECT_ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        status = wait_for(lambda: _all_alive(endpoint, tmp_path), 20.0, "both heartbeats alive")
        supervisor.kill()
        supervisor.wait()
        pids = [s.pid for s in status.services]
        wait_for(lambda: not any(running(pid) for pid in pids), 10.0, "orphans gone")
    finally:
        if supervisor.poll() is None:
            supervisor.kill()
            supervisor.wait()
