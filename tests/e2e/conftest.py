"""End-to-end helpers: the `orchard` CLI as a real subprocess, as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session", autouse=True)
def planning_maps() -> None:
    """The reachability map and its IRM, built once before any fleet starts: on a fresh clone
    the harvest service would otherwise build them while a test waits for the fleet to be up
    (a minute and more on a loaded 2-core machine)."""
    from services.harvest.placement.planner import PlanningMaps

    PlanningMaps.load()


@pytest.fixture(scope="session")
def default_world(tmp_path_factory) -> Path:
    """The default orchard (seed 11) as a world file, generated once."""
    world = tmp_path_factory.mktemp("world") / "w.json"
    assert orchard("world", "generate", "--seed", "11", "--out", str(world)).returncode == 0
    return world


@pytest.fixture(scope="session")
def lane_irm_tree1(tmp_path_factory, default_world: Path) -> tuple[dict, Path]:
    """`orchard demo --system irm --sides lane --trees tree1` on the default orchard: its report
    and recording. One run serves the relocation test (irm against rm) and the harvest chaos
    test (each faulted run against this one without a fault)."""
    cwd = tmp_path_factory.mktemp("lane_irm_tree1")
    recording = cwd / "irm.mcap"
    run = orchard("demo", "--system", "irm", "--sides", "lane", "--trees", "tree1", "--world",
                  str(default_world), "--record", str(recording), "--json", cwd=cwd, timeout=420)
    assert run.returncode == 0, run.stderr[-3000:]
    return last_json(run.stdout), recording


def orchard(*args: str, timeout: float = 120,
            cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli", *args], cwd=cwd or ROOT,
                          capture_output=True, text=True, timeout=timeout)


def last_json(stdout: str) -> dict:
    return json.loads(stdout.strip().splitlines()[-1])
