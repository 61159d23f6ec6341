"""A mission stops when its `orchard run` is told to (SIGINT or SIGTERM), and `orchard cancel`
stops one started elsewhere; either way the mission executor ends it `canceled`."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import free_port
from tests.e2e.conftest import last_json, orchard
from tests.e2e.fleet_helpers import FLEET_SIZE, alive_pids, fleet_status, missions_started
from tests.waiting import wait_for

pytestmark = [pytest.mark.e2e, pytest.mark.xdist_group("mission_cancel")]  # one fleet, one worker

INTO_THE_TOUR_S = 1.0


@pytest.fixture(scope="module")
def fleet(tmp_path_factory) -> Iterator[tuple[str, Path, Path]]:
    cwd = tmp_path_factory.mktemp("cancel")
    endpoint, run_dir = f"tcp/127.0.0.1:{free_port()}", cwd / "run"
    up = subprocess.Popen([sys.executable, "-m", "cli", "up", "--endpoint",
                           endpoint], cwd=cwd, stdout=subprocess.DEVNULL,
                          stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: len(alive_pids(fleet_status(endpoint, run_dir))) == FLEET_SIZE, 90,
                 "the fleet up")
        yield endpoint, run_dir, cwd
    finally:
        orchard("down", "--endpoint", endpoint, "--run-dir", str(run_dir), timeout=60)
        up.wait(30)


def _start_tour(endpoint: str, run_dir: Path, cwd: Path) -> subprocess.Popen:
    before = missions_started(run_dir)
    tour = subprocess.Popen(
        [sys.executable, "-m", "cli", "run", "--tour", "--json", "--endpoint",
         endpoint,
         "--run-dir", str(run_dir)], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    wait_for(lambda: missions_started(run_dir) > before, 60, "the tour under way")
    time.sleep(INTO_THE_TOUR_S)
    assert tour.poll() is None, tour.communicate()
    return tour


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_to_orchard_run_cancels_its_mission(fleet, signum) -> None:
    endpoint, run_dir, cwd = fleet
    tour = _start_tour(endpoint, run_dir, cwd)
    tour.send_signal(signum)
    _assert_canceled(tour)
    after = orchard("cancel", "--endpoint", endpoint, "--run-dir", str(run_dir), timeout=30)
    assert after.returncode == 1 and "nothing to cancel: no goal is running" in after.stderr


def test_orchard_cancel_stops_a_mission_started_elsewhere(fleet) -> None:
    endpoint, run_dir, cwd = fleet
    tour = _start_tour(endpoint, run_dir, cwd)
    canceled = orchard("cancel", "--json", "--endpoint", endpoint, "--run-dir", str(run_dir),
                       timeout=30)
    assert canceled.returncode == 0, canceled.stderr
    assert last_json(canceled.stdout)["canceled"]
    _assert_canceled(tour)


def _assert_canceled(tour: subprocess.Popen) -> None:
    """The mission ended early, canceled: at the stop it was driving to (that stop saying why)
    or, canceled between two stops, before the next."""
    out, err = tour.communicate(timeout=30)
    assert tour.returncode == 1, err[-2000:]
    report = last_json(out)
    assert report["canceled"] and len(report["stops"]) < 6, report
    assert all(s["reached"] or s["reason"] == "mission canceled" for s in report["stops"])
