"""`orchard experiment run --workers 2` killed with SIGTERM mid-way: it stops both fleets,
leaves no half-written run file, and the same command again runs the rest and keeps what
finished."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from tests.e2e.conftest import ROOT, last_json, orchard

pytestmark = pytest.mark.e2e
# Table 1 on one world, one tree, at one percentile: its pass, the pass twice more (noise) and
# the two checks (RI and MI at the 50th: a grid of fewer than six configurations checks all)
COMMAND = ("experiment", "run", "--tables", "1", "--seeds", "1", "--trees", "tree1",
           "--percentiles", "50", "--workers", "2", "--json")


def _left_running(out) -> str:
    return subprocess.run(["pgrep", "-af", str(out)], capture_output=True, text=True).stdout


def test_sigterm_stops_the_sweep_cleanly_and_a_rerun_completes_it(tmp_path) -> None:
    out = tmp_path / "exp"
    runs = out / "runs"
    sweep = subprocess.Popen([sys.executable, "-m", "cli", *COMMAND, "--out", str(out)],
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    deadline = time.monotonic() + 240
    while not list(runs.glob("*.json")) and time.monotonic() < deadline:
        assert sweep.poll() is None, sweep.stderr.read()[-3000:]
        time.sleep(0.5)
    time.sleep(8)  # the next runs' fleets are up and harvesting
    sweep.send_signal(signal.SIGTERM)
    stdout, stderr = sweep.communicate(timeout=90)
    assert sweep.returncode == 1, stderr[-3000:]
    assert last_json(stdout)["interrupted"] is True
    assert _left_running(out) == ""
    first = {p.name: p.stat().st_mtime_ns for p in runs.glob("*.json")}
    assert first and not list(runs.glob(".*"))  # no partial file
    assert all(json.loads((runs / name).read_text())["status"] == "done" for name in first)
    assert len(first) < 5

    again = orchard(*COMMAND, "--out", str(out), timeout=600)
    assert again.returncode == 0, again.stderr[-3000:]
    summary = last_json(again.stdout)
    assert summary["kept"] == len(first) and summary["done"] == 5 - len(first)
    assert all((runs / name).stat().st_mtime_ns == mtime for name, mtime in first.items())
    assert len(list(runs.glob("*.json"))) == 5
    for name in ("table1.csv", "report.md", "plots/table1.png"):
        assert (out / name).exists(), name
    assert _left_running(out) == ""
