"""Two short runs (one tree, basic in the lane) through a local Ray started with 2 CPUs: each a
task that starts its own fleet; both records come back done and no fleet is left running."""

from __future__ import annotations

import json
import subprocess

import pytest
from rich.console import Console

from evaluation.experiment.plan import RunSpec
from evaluation.experiment.sweep import RUNS_DIR, run_sweep

pytestmark = pytest.mark.integration
ray = pytest.importorskip("ray", reason="Ray is the cluster extra: pip install -e '.[cluster]' "
                                        "(CI installs it)")

CODE = "0" * 40


@pytest.fixture(scope="module", autouse=True)
def planning_maps() -> None:
    """Built before any fleet starts (on a fresh clone the first harvest service would)."""
    from services.harvest.placement.planner import PlanningMaps

    PlanningMaps.load()


def test_two_runs_go_through_a_local_ray_and_leave_no_fleet(tmp_path) -> None:
    from evaluation.experiment.cluster import ray_runner

    specs = [RunSpec(seed, "basic", "lane", trees=("tree1",)) for seed in (1, 2)]
    outcome = run_sweep(specs, tmp_path, CODE, ray_runner("local", num_cpus=2),
                        Console(quiet=True))
    assert outcome.done == 2 and not outcome.missing and not outcome.interrupted
    records = sorted((tmp_path / RUNS_DIR).glob("*.json"))
    assert [p.stem for p in records] == sorted(s.key(CODE) for s in specs)
    for path in records:
        record = json.loads(path.read_text())
        assert record["status"] == "done", record.get("error")
        stops = record["report"]["stops"]
        assert [s["tree_id"] for s in stops] == ["tree1"] and stops[0]["reached"]
        assert record["report"]["decisions"], "the pass records what it decided"
    assert not ray.is_initialized()  # a cluster started here is shut down after
    left = subprocess.run(["pgrep", "-f", str(tmp_path)], capture_output=True, text=True)
    assert left.stdout == "", f"fleet processes left running: {left.stdout}"
