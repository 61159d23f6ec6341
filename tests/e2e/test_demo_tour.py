"""`orchard demo --tour` end to end: every stop reached, and the recording replays."""

from __future__ import annotations

import pytest

from tests.e2e.conftest import last_json, orchard

pytestmark = pytest.mark.e2e


def test_demo_tour_reaches_every_stop_and_records_every_service(tmp_path) -> None:
    world, recording = tmp_path / "w.json", tmp_path / "t.mcap"
    assert orchard("world", "generate", "--seed", "11", "--out", str(world)).returncode == 0
    assert orchard("world", "check", str(world)).returncode == 0

    run = orchard("demo", "--tour", "--world", str(world), "--record", str(recording), "--json",
                  cwd=tmp_path, timeout=180)
    assert run.returncode == 0, run.stderr[-3000:]
    report = last_json(run.stdout)
    assert len(report["stops"]) == 6
    for stop in report["stops"]:
        assert stop["reached"], stop
        assert stop["position_error_m"] <= 0.10 and stop["yaw_error_deg"] <= 5.0
    assert report["sim_seconds"] > report["wall_seconds"] > 0
    # the tour itself; a fresh clone first builds the reachability map it caches (~10-15 s)
    assert report["total_wall_seconds"] - report["map_seconds"] < 60

    summary = orchard("replay", str(recording), "--summary", "--json")
    assert summary.returncode == 0, summary.stderr
    channels = last_json(summary.stdout)["channels"]
    services = {c["topic"].split("/")[2] for c in channels if c["count"] > 0}
    assert {"sim", "localise", "navigation", "control"} <= services
    assert all(c["schema_encoding"] == "jsonschema" for c in channels)
