"""`orchard up` as a user runs it: status, bad input on every query key, kill -9, `orchard down`."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from deploy.access import CLI_USER, find_credentials, service_user
from deploy.client import SupervisorUnreachable, query_status
from fabric.config import zenoh_config
from fabric.node import error_text
from fabric.transport import ZenohTransport
from schemas.keys import Keys
from services.recorder.replay import summarize
from tests.conftest import free_port
from tests.e2e.conftest import last_json, orchard
from tests.e2e.fleet_helpers import FLEET_SIZE
from tests.waiting import wait_for

pytestmark = pytest.mark.e2e

ROBOT = "husky1"  # the fleet file's

GARBAGE = (b"\xff\xfe\x00 not json", b'{"definitely": ["not", "this", "schema"]}')


def _status(endpoint: str, run_dir: Path) -> dict | None:
    """The fleet's status as `orchard status --json` prints it, asked in-process (each CLI
    start costs a cold Python and Zenoh start: too slow to time a restart with) with the CLI's
    credentials from the fleet's run directory."""
    credentials = find_credentials(run_dir, endpoint, CLI_USER)
    if credentials is None:  # not written before the router is up
        return None
    try:
        return query_status(endpoint, ROBOT, timeout=1.0,
                            credentials=credentials).model_dump(mode="json")
    except SupervisorUnreachable:
        return None




def _pids(status: dict) -> dict[str, int]:
    return {s["name"]: s["pid"] for s in status["services"] if s["alive"]}


@pytest.fixture
def fleet(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    recording = tmp_path / "fleet.mcap"
    process = subprocess.Popen(
        [sys.executable, "-m", "cli", "up", "--endpoint", endpoint,
         "--record", str(recording)], cwd=tmp_path, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    try:
        run_dir = tmp_path / "run"
        status = wait_for(
            lambda: (s := _status(endpoint, run_dir)) and len(_pids(s)) == FLEET_SIZE and s, 90)
        assert status["robot"] == ROBOT
        yield endpoint, process, recording, status, run_dir
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            process.wait(30)


def test_fleet_survives_bad_input_and_kill_9_and_stops_cleanly(fleet) -> None:
    endpoint, process, recording, status, run_dir = fleet
    pids = _pids(status)
    # each queryable asked by a user that may ask it: the CLI the mission and the supervisor,
    # the mission executor's credentials navigation and the simulator
    askers = {}
    for user in (CLI_USER, service_user("control")):
        askers[user] = ZenohTransport(zenoh_config(
            connect=[endpoint], credentials=find_credentials(run_dir, endpoint, user)))
    keys = Keys(status["robot"])
    by_user = {CLI_USER: [*keys.mission.queryables, keys.fleet_status, keys.fleet_shutdown],
               service_user("control"): [keys.camera_capture, keys.gripper,
                                         *keys.arm.queryables, *keys.navigate.queryables]}
    try:
        for user, query_keys in by_user.items():
            transport = askers[user]
            for key in query_keys:
                for payload in GARBAGE:
                    # a new session needs a moment before its first query finds a route
                    replies = wait_for(lambda k=key, p=payload, t=transport: t.query(k, p, 2),
                                       10, f"a reply on {key}")
                    assert len(replies) == 1, f"{key}: {len(replies)} replies"
                    assert not replies[0].ok, f"{key} accepted {payload!r}"
                    assert error_text(replies[0].payload), key
    finally:
        for transport in askers.values():
            transport.close()
    assert _pids(_status(endpoint, run_dir)) == pids, "a service died of bad input"

    os.kill(pids["navigation"], signal.SIGKILL)
    killed = time.monotonic()
    back = wait_for(lambda: (s := _status(endpoint, run_dir)) and
                       _pids(s).get("navigation") not in (None, pids["navigation"]) and s, 15)
    assert time.monotonic() - killed < 5.0
    assert next(s for s in back["services"] if s["name"] == "navigation")["restarts"] == 1
    shown = orchard("status", "--json", "--endpoint", endpoint, "--run-dir", str(run_dir),
                    timeout=30)
    assert shown.returncode == 0 and _pids(last_json(shown.stdout)) == _pids(back)

    down = orchard("down", "--endpoint", endpoint, "--run-dir", str(run_dir), timeout=60)
    assert down.returncode == 0, down.stderr
    assert process.wait(30) == 0
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    summary = summarize(recording)
    assert summary["complete"] and summary["message_count"] > 0
