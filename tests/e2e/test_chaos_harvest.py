"""Chaos in the middle of a harvest: irm on one tree in the paper's protocol (its lane stop,
then the view and grasp stations it relocates to), and kill -9 of one service the moment the
simulator's log says the first fruit was grasped (the arm is carrying it to the bin). The
supervisor brings the service back; the mission executor sends the stop's harvest again once it
is back, and the run finishes, harvesting at least the no-fault run's count minus one fruit,
never attempting a fruit already in the bin, with every recording readable. Control killed ends
the run, which says how to go on: `orchard run --resume` finishes the mission from the
executor's journal, reported as one mission, with the outcomes of the harvest the killed
executor left running (adopted by goal id, not sent again). Each victim gets a fleet of its
own: a kill leaves the bin and the robot where the fault left them."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from services.recorder.replay import summarize
from tests.conftest import free_port
from tests.e2e.conftest import last_json, orchard
from tests.e2e.fleet_helpers import FLEET_SIZE, alive_pids, fleet_status, processes_mentioning
from tests.waiting import wait_for

pytestmark = pytest.mark.e2e
TREE = "tree1"  # the no-fault run is the session's `lane_irm_tree1`
GRASPED = "gripper grasp: ok=True"


def _twice_after_binned(report: dict, world: dict) -> list[str]:
    """True fruits an attempt went to after an earlier attempt had harvested them (each
    attempt's perceived position matched to the nearest true fruit within 5 cm)."""
    truth = {f["id"]: np.array(f["position"]) for f in world["fruits"]}
    binned, twice = set(), []
    for stop in report["stops"]:
        for o in stop["outcomes"]:
            if o["outcome"] == "skipped":
                continue
            seen = np.array([o["position_map"][k] for k in "xyz"])
            fruit, distance = min(((i, float(np.linalg.norm(p - seen))) for i, p in truth.items()),
                                  key=lambda pair: pair[1])
            if distance <= 0.05 and fruit in binned:
                twice.append(fruit)
            if o["outcome"] == "harvested" and distance <= 0.05:
                binned.add(fruit)
    return twice


def _harvest(tmp_path: Path, world: Path, victim: str) -> tuple[dict, float | None]:
    """The run's report, and how long the killed service took to come back."""
    endpoint, run_dir = f"tcp/127.0.0.1:{free_port()}", tmp_path / "run"
    up = subprocess.Popen(
        [sys.executable, "-m", "cli", "up", "--endpoint", endpoint, "--world", str(world),
         "--record", str(tmp_path / "chaos.mcap")], cwd=tmp_path, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL)
    run, restart_s, recordings = None, None, []
    try:
        pids = wait_for(
            lambda: len(p := alive_pids(fleet_status(endpoint, run_dir))) == FLEET_SIZE and p,
            90, "the fleet up")
        run = subprocess.Popen(
            [sys.executable, "-m", "cli", "run", "--system", "irm", "--sides", "lane",
             "--trees", TREE, "--judge", "--json", "--endpoint", endpoint,
             "--run-dir", str(run_dir)],
            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        sim_log = run_dir / "logs" / "sim.log"
        wait_for(lambda: sim_log.exists() and GRASPED in sim_log.read_text(), 240,
                 "the first fruit grasped")
        os.kill(pids[victim], signal.SIGKILL)
        killed = time.monotonic()
        wait_for(lambda: alive_pids(fleet_status(endpoint, run_dir)).get(victim)
                 not in (None, pids[victim]), 30, f"{victim} restarted")
        restart_s = time.monotonic() - killed
        out, err = run.communicate(timeout=420)
        if victim == "control":  # the run ends; its journal says how to go on
            assert run.returncode == 1 and "orchard run --resume" in " ".join(err.split()), err
            resumed = orchard("run", "--resume", "--judge", "--json", "--endpoint", endpoint,
                              "--run-dir", str(run_dir), cwd=tmp_path, timeout=420)
            out, err = resumed.stdout, resumed.stderr
        assert out.strip(), err[-3000:]
        report = last_json(out)
        report["exit"] = resumed.returncode if victim == "control" else run.returncode
        report["twice"] = _twice_after_binned(report, json.loads(world.read_text()))
        recordings = fleet_status(endpoint, run_dir).recordings
    finally:
        if run is not None and run.poll() is None:
            run.kill()
            run.wait()
        down = orchard("down", "--endpoint", endpoint, "--run-dir", str(run_dir), timeout=60)
        up.wait(30)
    assert down.returncode == 0, down.stderr
    assert processes_mentioning(endpoint) == []
    assert recordings and all(summarize(Path(p))["message_count"] > 0 for p in recordings)
    return report, restart_s


@pytest.mark.parametrize("victim", ["harvest", "perception", "sim", "navigation", "recorder",
                                    "control"])
def test_a_harvest_survives_a_service_killed_mid_pick(tmp_path, default_world, lane_irm_tree1,
                                                      victim) -> None:
    no_fault = lane_irm_tree1[0]
    report, restart_s = _harvest(tmp_path, default_world, victim)
    failed = [o["reason"] for s in report["stops"] for o in s["outcomes"]
              if o["outcome"] == "failed"]
    print(f"{victim}: back in {restart_s:.1f} s; harvested {report['harvested']} against "
          f"{no_fault['harvested']} without the fault; exit {report['exit']}; failed stops "
          f"{report['stops_failed']}; failed attempts {failed}")
    assert report["exit"] == 0 and report["stops_failed"] == [], report["stops_failed"]
    assert report["harvested"] >= no_fault["harvested"] - 1
    assert report["twice"] == []
    nominal = [(s["tree_id"], s["side"]) for s in report["stops"] if not s["station"]]
    assert nominal == [(TREE, "lane")]  # one mission, its stop once
    if victim == "control":  # the harvest it left running was adopted: its outcomes reported
        # the kill came at the first grasp, at the stop where the no-fault run first harvested
        # (a station: the lane stop may reach none of the fruit hung on the wood); the resumed
        # report lists the adopted stop first, so it is found by where it stood
        first = next(s for s in no_fault["stops"]
                     if any(o["outcome"] == "harvested" for o in s["outcomes"]))
        stop = min(report["stops"], key=lambda s: math.dist(
            (s["target"]["x"], s["target"]["y"]), (first["target"]["x"], first["target"]["y"])))
        assert any(o["outcome"] == "harvested" for o in stop["outcomes"]), (first, stop)
    assert any(s["station"] for s in report["stops"])  # and the relocation after the fault
