"""End-to-end helpers: the `orchard` CLI as a real subprocess, as a user runs it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from filelock import FileLock

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session", autouse=True)
def planning_maps() -> None:
    """The reachability map and its IRM, built once before any fleet starts: on a fresh clone
    the harvest service would otherwise build them while a test waits for the fleet to be up
    (a minute and more on a loaded 2-core machine)."""
    from services.harvest.placement.planner import PlanningMaps

    PlanningMaps.load()


@pytest.fixture(scope="session")
def shared_dir(tmp_path_factory, worker_id: str) -> Path:
    """A directory every pytest-xdist worker of this run sees (each worker's own base otherwise
    differs), for what the workers make once between them."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if worker_id != "master" else base


def made_once(shared: Path, name: str, make: Callable[[Path], dict]) -> dict:
    """`make(directory)`'s result, made by whichever worker asks first; the others wait for it
    and read it back (a failure is raised in every worker that asks)."""
    directory, result = shared / name, shared / f"{name}.json"
    with FileLock(str(shared / f"{name}.lock")):
        if not result.exists():
            directory.mkdir(exist_ok=True)
            try:
                made = {"ok": True, "value": make(directory)}
            except Exception as exc:  # handed to every worker that asks
                made = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
            result.write_text(json.dumps(made))
    made = json.loads(result.read_text())
    if not made["ok"]:
        pytest.fail(f"{name}: {made['error']}")
    return made["value"]


def _generate_default_world(directory: Path) -> dict:
    world = directory / "w.json"
    generated = orchard("world", "generate", "--seed", "11", "--out", str(world))
    assert generated.returncode == 0, generated.stderr[-3000:]
    return {"world": str(world)}


@pytest.fixture(scope="session")
def default_world(shared_dir: Path) -> Path:
    """The default orchard (seed 11) as a world file, generated once."""
    return Path(made_once(shared_dir, "default_world", _generate_default_world)["world"])


@pytest.fixture(scope="session")
def lane_irm_tree1(shared_dir: Path, default_world: Path) -> tuple[dict, Path]:
    """`orchard demo --system irm --sides lane --trees tree1` on the default orchard: its report
    and recording. One run serves the relocation test (irm against rm) and the harvest chaos
    test (each faulted run against this one without a fault), whichever worker runs them."""

    def demo(directory: Path) -> dict:
        recording = directory / "irm.mcap"
        run = orchard("demo", "--system", "irm", "--sides", "lane", "--trees", "tree1",
                      "--world", str(default_world), "--record", str(recording), "--json",
                      cwd=directory, timeout=420)
        assert run.returncode == 0, run.stderr[-3000:]
        return {"report": last_json(run.stdout), "recording": str(recording)}

    made = made_once(shared_dir, "lane_irm_tree1", demo)
    return made["report"], Path(made["recording"])


def orchard(*args: str, timeout: float = 120, cwd: Path | None = None,
            env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli", *args], cwd=cwd or ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else os.environ | env)


def last_json(stdout: str) -> dict:
    return json.loads(stdout.strip().splitlines()[-1])
