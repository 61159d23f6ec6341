"""Chaos: during a tour, kill -9 one service of the fleet (one per run). Navigation and the
recorder come back and the tour still reaches every stop; for the simulator and the mission
executor the tour either survives too or ends with a reason that says what happened, within 5 s
of the kill. Every recording file the fleet wrote opens, and nothing is left running after
`orchard down`."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from services.recorder.replay import summarize
from tests.conftest import free_port
from tests.e2e.conftest import last_json, orchard
from tests.e2e.fleet_helpers import (
    FLEET_SIZE,
    alive_pids,
    fleet_status,
    missions_started,
    processes_mentioning,
)
from tests.waiting import wait_for

pytestmark = pytest.mark.e2e

SERVICES = ("sim", "navigation", "control", "recorder")
KILL_AFTER_S = 2.0  # into the tour: the base is driving to the first tree
MUST_SURVIVE = {"navigation", "recorder"}


@pytest.mark.parametrize("victim", SERVICES)
def test_a_tour_survives_or_explains_a_killed_service(tmp_path, victim: str) -> None:
    endpoint, run_dir = f"tcp/127.0.0.1:{free_port()}", tmp_path / "run"
    up = subprocess.Popen(
        [sys.executable, "-m", "cli", "up", "--endpoint", endpoint,
         "--record", str(tmp_path / "chaos.mcap")], cwd=tmp_path, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL)
    tour = None
    try:
        pids = wait_for(
            lambda: len(p := alive_pids(fleet_status(endpoint, run_dir))) == FLEET_SIZE and p,
            90, "the fleet up")
        tour = subprocess.Popen(
            [sys.executable, "-m", "cli", "run", "--tour", "--json",
             "--endpoint", endpoint, "--run-dir", str(run_dir)], cwd=tmp_path,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(lambda: missions_started(run_dir) > 0, 60, "the tour under way")
        time.sleep(KILL_AFTER_S)
        assert tour.poll() is None, "the tour ended before the kill"
        os.kill(pids[victim], signal.SIGKILL)
        killed = time.monotonic()
        back = wait_for(lambda: alive_pids(fleet_status(endpoint, run_dir)).get(victim)
                        not in (None, pids[victim]), 15, f"{victim} restarted")
        assert back
        restart_s = time.monotonic() - killed
        out, err = tour.communicate(timeout=180)
        ended_s = time.monotonic() - killed
        recordings = fleet_status(endpoint, run_dir).recordings
        survived = tour.returncode == 0 and last_json(out)["reached"] == 6
        missed = [(s["tree_id"], s["reason"]) for s in last_json(out)["stops"]
                  if not s["reached"]] if out.strip() else []
        print(f"{victim}: back in {restart_s:.1f} s; tour "
              f"{'reached 6/6' if survived else 'ended: ' + err.strip()[-300:]} "
              f"{ended_s:.1f} s after the kill; missed {missed}; recordings {recordings}")
        if victim in MUST_SURVIVE or survived:
            assert survived, err[-2000:]
        else:
            assert ended_s < 5.0, f"the tour took {ended_s:.1f} s to end"
            assert victim in err or "action server" in err or "simulator" in err, err[-2000:]
    finally:
        if tour is not None and tour.poll() is None:
            tour.kill()
            tour.wait()
        down = orchard("down", "--endpoint", endpoint, "--run-dir", str(run_dir), timeout=60)
        up.wait(30)
    assert down.returncode == 0, down.stderr
    assert processes_mentioning(endpoint) == []
    assert recordings and all(summarize(Path(path))["message_count"] > 0
                              for path in recordings)
    if victim == "recorder":
        assert len(recordings) == 2, recordings  # the restarted recorder went on in a new file
