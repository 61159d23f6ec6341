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


def orchard(*args: str, timeout: float = 120,
            cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli", *args], cwd=cwd or ROOT,
                          capture_output=True, text=True, timeout=timeout)


def last_json(stdout: str) -> dict:
    return json.loads(stdout.strip().splitlines()[-1])
