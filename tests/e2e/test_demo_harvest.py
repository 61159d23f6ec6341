"""`orchard demo --system irm` on one tree, from both lanes, end to end through the supervisor:
recorder, simulator, perception, navigation, harvest and control as their own processes. The
report's harvest is the simulator's judgement (its truth, read by the CLI alone)."""

from __future__ import annotations

import pytest

from tests.e2e.conftest import last_json, orchard

pytestmark = pytest.mark.e2e


def test_irm_harvests_a_tree_as_the_simulator_judges(tmp_path) -> None:
    world, recording = tmp_path / "w.json", tmp_path / "h.mcap"
    assert orchard("world", "generate", "--seed", "11", "--out", str(world)).returncode == 0
    run = orchard("demo", "--system", "irm", "--trees", "tree3", "--world", str(world),
                  "--record", str(recording), "--json", cwd=tmp_path, timeout=420)
    assert run.returncode == 0, run.stderr[-3000:]
    report = last_json(run.stdout)
    tree = report["per_tree"]["tree3"]
    # measured: 6 or 7 of tree3's 13 fruits hung on its wood in seven runs (it was 60 % and more
    # of the fruit the generator placed by the arm's reach); the bar leaves one for the host's
    # timing, which moves the swaying fruit under the jaws
    assert tree["fruits"] >= 5 and tree["harvested"] >= 0.35 * tree["fruits"], tree
    # what the robot believed it harvested is what the simulator counts in the bin
    believed = sum(o["outcome"] == "harvested" for stop in report["stops"]
                   for o in stop["outcomes"])
    assert believed == tree["harvested"] == report["harvested"]
    assert report["attempts"] == tree["attempts"] >= tree["harvested"]
    assert report["system"] == "irm" and report["mission_seconds"] > 0
    # no arm or base touched wood or a post (measured: none in five runs since the arm folds
    # for driving, 0 and 2 before; a planted fault shows the judge would see them:
    # test_demo_planted_fault.py)
    assert report["collisions"] == 0, [c for c in report["contacts"] if c["kind"] != "fruit"]
    # round the row's end to the far lane, and the tree seen from there too
    sides = [(stop["side"], stop["reached"]) for stop in report["stops"] if not stop["station"]]
    assert sides == [("lane", True), ("far", True)], sides

    summary = orchard("replay", str(recording), "--summary", "--json")
    assert summary.returncode == 0, summary.stderr
    channels = {c["topic"]: c["count"] for c in last_json(summary.stdout)["channels"]}
    for subject in ("harvest/harvest/_action/feedback", "harvest/harvest/_action/result",
                    "perception/fruit_reports", "perception/detections",
                    "perception/fruit_markers"):
        assert any(topic.endswith(subject) and count > 0 for topic, count in channels.items()), \
            subject
