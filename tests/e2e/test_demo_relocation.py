"""The paper's protocol end to end (`--sides lane`, one tree): rm harvests from the tree's nominal
stop alone; irm also looks from view stations for what that stop did not see, one of them in the
other lane, and harvests more, as the simulator judges. The recording shows the unseen canopy."""

from __future__ import annotations

import pytest

from tests.e2e.conftest import last_json, orchard

pytestmark = pytest.mark.e2e


def test_irm_looks_from_the_other_lane_and_harvests_more_than_rm(tmp_path, default_world,
                                                                 lane_irm_tree1) -> None:
    run = orchard("demo", "--system", "rm", "--sides", "lane", "--trees", "tree1", "--world",
                  str(default_world), "--record", str(tmp_path / "rm.mcap"), "--json",
                  cwd=tmp_path, timeout=420)
    assert run.returncode == 0, run.stderr[-3000:]
    rm = last_json(run.stdout)
    assert [s["station"] for s in rm["stops"]] == [False]
    irm, recording = lane_irm_tree1
    sides = [(s["side"], s["station"]) for s in irm["stops"]]
    assert sides[0] == ("lane", False) and ("far", True) in sides, sides
    assert irm["harvested"] > rm["harvested"], (irm["harvested"], rm["harvested"])
    assert irm["failed_attempts"] == 0

    summary = orchard("replay", str(recording), "--summary", "--json")
    channels = {c["topic"]: c["count"] for c in last_json(summary.stdout)["channels"]}
    for subject in ("perception/canopy_markers", "navigation/world_scene",
                    "navigation/grid_view"):
        assert any(t.endswith(subject) and n > 0 for t, n in channels.items()), subject
    picture = tmp_path / "unseen.png"
    drawn = orchard("replay", str(recording), "--unseen-plot", str(picture), "--tree", "tree1",
                    "--json")
    assert drawn.returncode == 0, drawn.stderr
    shown = last_json(drawn.stdout)
    assert picture.stat().st_size > 10_000
    assert shown["unseen_last"] < shown["unseen_first"]
