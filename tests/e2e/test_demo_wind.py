"""Wind and the closed-loop final approach end to end: `orchard demo --wind moderate` harvests
one tree, most picks servoed (a neighbour in a cluster may hide the target), the gripper closing on
nothing at most three times, and the recording's evaluation channel shows the fruits swaying."""

from __future__ import annotations

import json

import numpy as np
import pytest

from services.recorder.replay import messages_in_log_order
from tests.e2e.conftest import last_json, orchard

pytestmark = pytest.mark.e2e


def test_a_harvest_in_moderate_wind_is_servoed_and_the_truth_shows_the_sway(tmp_path) -> None:
    world = tmp_path / "w.json"
    # seed 14: its tree1 has five fruits within an arm's length of the nominal stop that rm
    # harvests from (the default seed 11's tree1 has none: the generator hangs fruit on the
    # wood, not within reach)
    assert orchard("world", "generate", "--seed", "14", "--out", str(world)).returncode == 0
    recording = tmp_path / "wind.mcap"
    run = orchard("demo", "--system", "rm", "--sides", "lane", "--trees", "tree1", "--world",
                  str(world), "--wind", "moderate", "--record", str(recording), "--json",
                  cwd=tmp_path, timeout=420)
    assert run.returncode == 0, run.stderr[-3000:]
    report = last_json(run.stdout)
    attempts = [o for s in report["stops"] for o in s["outcomes"] if o["outcome"] != "skipped"]
    # Measured on the clustered crop in moderate wind (three runs): 4 harvested with one
    # failed attempt, 3 with two, 3 with three. A grasp fell short of its fruit (4.7 cm ahead of the
    # tcp, beyond the finger tips: a sway along the approach on top of the estimate's error)
    # and was tried again; a neighbour in a cluster was knocked off by the hand.
    closed_on_nothing = [o for o in attempts if o["reason"] == "the gripper closed on nothing"]
    assert report["harvested"] >= 3 and report["failed_attempts"] <= 3, report["harvested"]
    assert len(closed_on_nothing) <= 3, attempts
    # In a cluster a neighbour may hide the target from the close look: the servo then grasps
    # at the estimate, uncorrected (measured: 4 of 5 picks corrected, and 3 of 5)
    assert 2 * sum(o["correction_m"] is not None for o in attempts) >= len(attempts), attempts

    rest = {f["id"]: np.array(f["position"]) for f in json.loads(world.read_text())["fruits"]}
    sway = []
    for topic, _, data in messages_in_log_order(recording):
        if topic.endswith("sim/evaluation/ground_truth"):
            sway += [np.linalg.norm(np.array([f["position"][k] for k in "xyz"]) - rest[f["id"]])
                     for f in json.loads(data)["fruits"] if f["state"] == "on_tree"]
    assert sway and float(np.median(sway)) > 0.003 and max(sway) <= 0.031
