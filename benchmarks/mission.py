"""One whole mission, as `orchard demo` runs it, on this checkout and on a baseline commit.

Each side runs `python -m cli demo --json` in its own checkout (the baseline in a git worktree
made for the run, sharing this checkout's reachability maps), and prints side by side: wall
time (fleet start included), mission time, the fruits harvested, the failed attempts, the
simulator's speed (per mode where its log gives it), the CPU seconds of every fleet process
(sampled from /proc) and the wall time of each phase of the mission (from the recording: the
harvest's and the mission's feedback phases).

    python benchmarks/mission.py [--system irm] [--world FILE] [--trees tree1,tree2]
                                 [--sides lane|both] [--baseline REV | --no-baseline]
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[1]
# the last commit before the mission-speed work: paced at 5x, the camera limited in wall time
BASELINE = "d4f254c"
TICKS = os.sysconf("SC_CLK_TCK")
OLD_FACTOR = re.compile(r"factor ([0-9.]+) achieved")
MODE_TOTAL = re.compile(r"(driving|arm|idle) ([0-9.]+)x \(([0-9.]+) sim s in ([0-9.]+) s\)")
PHASE_KEYS = ("harvest/_action/feedback", "mission/_action/feedback")


class CpuSampler:
    """CPU seconds of a process and its children, by the service each child runs, sampled
    until stopped (a restarted service's processes add up)."""

    def __init__(self, pid: int, period_s: float = 1.0) -> None:
        self._pid, self._period, self._stop = pid, period_s, threading.Event()
        self.seconds: dict[tuple[str, int], float] = {}
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> CpuSampler:
        self._thread.start()
        return self

    def __exit__(self, *_) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        while not self._stop.wait(self._period):
            self._sample()

    def _sample(self) -> None:
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
                cmdline = (stat.parent / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue  # it ended between the listing and the read
            pid = int(stat.parent.name)
            if pid == self._pid:
                name = "cli+supervisor"
            elif int(fields[1]) == self._pid and b"-m" in cmdline:
                name = cmdline[cmdline.index(b"-m") + 1].decode().removeprefix("services.")
            else:
                continue
            self.seconds[name, pid] = (int(fields[11]) + int(fields[12])) / TICKS

    def by_service(self) -> dict[str, float]:
        total: Counter[str] = Counter()
        for (name, _), seconds in self.seconds.items():
            total[name] += seconds
        return dict(total)


def run_demo(checkout: Path, args: argparse.Namespace) -> dict:
    """One `orchard demo` in `checkout`; its figures."""
    with tempfile.TemporaryDirectory(prefix="orchard-bench-") as tmp:
        run_dir = Path(tmp)
        command = [sys.executable, "-m", "cli", "demo", "--system", args.system, "--json",
                   "--run-dir", str(run_dir), "--record", str(run_dir / "mission.mcap"),
                   "--sides", args.sides]
        if args.world is not None:
            command += ["--world", str(args.world.resolve())]
        if args.trees:
            command += ["--trees", args.trees]
        started = time.monotonic()
        process = subprocess.Popen(command, cwd=checkout, stdout=subprocess.PIPE,
                                   stderr=subprocess.DEVNULL, text=True)
        with CpuSampler(process.pid) as cpu:
            stdout, _ = process.communicate()
        wall = time.monotonic() - started
        report = _last_json(stdout)
        log = (run_dir / "logs" / "sim.log").read_text()
        phases = phase_seconds(run_dir / "mission.mcap")
    return {"wall_s": wall, "exit": process.returncode,
            "fleet_start_s": report.get("fleet_startup_seconds"),
            "mission_s": report.get("mission_seconds", report.get("sim_seconds")),
            "harvested": f"{report.get('harvested')}/{report.get('fruits')}",
            "failed": report.get("failed_attempts"), **sim_speed(log),
            "cpu": cpu.by_service(), "phases": phases}


def _last_json(stdout: str) -> dict:
    for line in reversed(stdout.splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise SystemExit(f"the demo printed no JSON report:\n{stdout[-2000:]}")


def sim_speed(log: str) -> dict:
    """The simulator's factor in each mode (driving, arm, idle), summed over its periodic log
    lines (every 10 sim s), or the mean of its 'factor achieved' lines (older code: one pace)."""
    periods = [line for line in log.splitlines() if "; factor " in line]
    if periods:
        sim: Counter[str] = Counter()
        wall: Counter[str] = Counter()
        for line in periods:
            for mode, _, sim_s, wall_s in MODE_TOTAL.findall(line):
                sim[mode] += float(sim_s)
                wall[mode] += float(wall_s)
        return {f"sim_x_{mode}": sim[mode] / wall[mode] for mode in sim if wall[mode] > 0}
    factors = [float(f) for f in OLD_FACTOR.findall(log)]
    return {"sim_x_all": sum(factors) / len(factors) if factors else float("nan")}


def phase_seconds(recording: Path) -> dict[str, float]:
    """Wall seconds in each phase: from one feedback message to the next, by the phase the
    harvest (or, between harvests, the mission) reported."""
    marks: list[tuple[float, str]] = []
    with recording.open("rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages():
            if channel.topic.endswith(PHASE_KEYS):
                source = "harvest" if "harvest/" in channel.topic else "mission"
                phase = json.loads(message.data)["feedback"]["phase"]
                marks.append((message.log_time / 1e9, f"{source}:{phase}"))
    marks.sort()
    seconds: Counter[str] = Counter()
    for (t, phase), (t_next, _) in itertools.pairwise(marks):
        seconds[phase] += t_next - t
    return dict(seconds)


def baseline_checkout(rev: str, into: Path) -> Path:
    """A worktree of `rev` with this checkout's maps (the map cache checks that they fit)."""
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(into), rev],
                   check=True, capture_output=True)
    (into / "maps").mkdir(exist_ok=True)
    for built in (ROOT / "maps").glob("*.npz"):
        shutil.copy2(built, into / "maps" / built.name)
    return into


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", choices=("basic", "rm", "irm"), default="irm")
    parser.add_argument("--world", type=Path, default=None,
                        help="world file (default: the demo's generated one)")
    parser.add_argument("--trees", default=None, help="comma-separated tree ids (default: all)")
    parser.add_argument("--sides", choices=("lane", "both"), default="both")
    parser.add_argument("--baseline", default=BASELINE, help=f"commit (default {BASELINE})")
    parser.add_argument("--no-baseline", action="store_true", help="this checkout only")
    args = parser.parse_args()
    results = {}
    if not args.no_baseline:
        with tempfile.TemporaryDirectory(prefix="orchard-baseline-") as tmp:
            checkout = baseline_checkout(args.baseline, Path(tmp) / "checkout")
            try:
                results[f"baseline {args.baseline}"] = run_demo(checkout, args)
            finally:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(checkout)], check=False, capture_output=True)
    results["this checkout"] = run_demo(ROOT, args)
    print_table(args, results)


def print_table(args: argparse.Namespace, results: dict[str, dict]) -> None:
    print(f"orchard demo --system {args.system} --sides {args.sides} on "
          f"{args.world or 'the default world'}, trees {args.trees or 'all'}")
    print(f"{'':28}" + "".join(f"{name:>22}" for name in results))
    scalars = sorted({k for r in results.values() for k in r if k not in ("cpu", "phases")},
                     key=lambda k: (not k.startswith(("wall", "exit", "fleet", "mission",
                                                      "harvested", "failed")), k))
    for row in scalars:
        print(f"{row:28}" + "".join(f"{_cell(r.get(row, '-')):>22}" for r in results.values()))
    for group in ("cpu", "phases"):
        names = sorted({k for r in results.values() for k in r[group]})
        for name in names:
            print(f"{group + ' ' + name:28}"
                  + "".join(f"{_cell(r[group].get(name, 0.0)):>22}" for r in results.values()))


def _cell(value) -> str:
    return f"{value:.1f}" if isinstance(value, float) else str(value)


if __name__ == "__main__":
    main()
