"""One whole mission, as `orchard demo` runs it, with the old settings and the new in one run.

Starts the fleet in this process (as `orchard demo` does), runs one system on one world, and
prints per setting: wall time (fleet start included), mission time, the fruits harvested, the
simulator's achieved real-time factor (the mean over its periodic log lines) and the CPU seconds
of every fleet process, sampled from /proc. The settings differ only in what `SETTINGS` names,
so the columns compare like with like on the same machine in the same run.

    python benchmarks/mission.py [--system basic] [--world FILE] [--trees tree1,tree2]
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
import threading
import time
from pathlib import Path

from rich.console import Console

from cli.argtypes import tree_ids
from cli.fleet import Launch, demo
from cli.world import DEFAULT_WORLD_SEED
from schemas.mission import MissionGoal

# "before": the simulator senses every step; "after": it reuses a still scene's readings
SETTINGS = {"before": {"reuse_still_sensing": False}, "after": {}}
TICKS = os.sysconf("SC_CLK_TCK")
FACTOR = re.compile(r"factor ([0-9.]+) achieved")


class CpuSampler:
    """CPU seconds of this process's children, by the service each runs, sampled until stopped
    (a restarted service's processes add up)."""

    def __init__(self, period_s: float = 1.0) -> None:
        self._period, self._stop = period_s, threading.Event()
        self.seconds: dict[tuple[str, int], float] = {}
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> CpuSampler:
        self._thread.start()
        return self

    def __exit__(self, *_) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()

    def _run(self) -> None:
        while not self._stop.wait(self._period):
            self._sample()

    def _sample(self) -> None:
        me = str(os.getpid())
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
                cmdline = (stat.parent / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue  # it ended between the listing and the read
            if fields[1] != me or b"-m" not in cmdline:
                continue
            name = cmdline[cmdline.index(b"-m") + 1].decode().removeprefix("services.")
            self.seconds[name, int(stat.parent.name)] = (int(fields[11]) + int(fields[12])) / TICKS

    def by_service(self) -> dict[str, float]:
        total: dict[str, float] = {}
        for (name, _), seconds in self.seconds.items():
            total[name] = total.get(name, 0.0) + seconds
        return total


def run_setting(name: str, overrides: dict, args: argparse.Namespace, console: Console) -> dict:
    with tempfile.TemporaryDirectory(prefix=f"orchard-bench-{name}-") as tmp:
        run_dir = Path(tmp)
        launch = Launch(fleet_file=None, endpoint=None, robot=None, world=args.world,
                        record=run_dir / "mission.mcap", default_seed=DEFAULT_WORLD_SEED,
                        run_dir=run_dir, sim_config=overrides)
        goal = MissionGoal(kind="harvest", system=args.system, tree_ids=args.trees,
                           sides=args.sides)
        own = os.times()
        started = time.monotonic()
        with CpuSampler() as cpu:
            report = demo(launch, goal, console)
        wall = time.monotonic() - started
        cli = sum(os.times()[:2]) - sum(own[:2])
        factors = [float(f) for f in FACTOR.findall((run_dir / "logs" / "sim.log").read_text())]
    return {"wall_s": wall, "mission_s": report.get("mission_seconds", report["sim_seconds"]),
            "harvested": f"{report.get('harvested')}/{report.get('fruits')}",
            "failed": report.get("failed_attempts"),
            "sim_factor": sum(factors) / len(factors) if factors else float("nan"),
            "cpu": {**cpu.by_service(), "cli+supervisor": cli}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--system", choices=("basic", "rm", "irm"), default="basic")
    parser.add_argument("--world", type=Path, default=None,
                        help=f"world file (default: generated with seed {DEFAULT_WORLD_SEED})")
    parser.add_argument("--trees", type=tree_ids, default=None)
    parser.add_argument("--sides", choices=("lane", "both"), default="lane")
    args = parser.parse_args()
    console = Console(stderr=True)
    results = {name: run_setting(name, overrides, args, console)
               for name, overrides in SETTINGS.items()}
    print(f"{args.system} on {args.world or f'world {DEFAULT_WORLD_SEED}'}, "
          f"trees {args.trees or 'all'}, sides {args.sides}")
    print(f"{'':22}" + "".join(f"{name:>12}" for name in results))
    for row in ("wall_s", "mission_s", "harvested", "failed", "sim_factor"):
        print(f"{row:22}" + "".join(f"{_cell(r[row]):>12}" for r in results.values()))
    services = sorted({s for r in results.values() for s in r["cpu"]})
    for service in services:
        print(f"{'cpu_s ' + service:22}"
              + "".join(f"{_cell(r['cpu'].get(service, 0.0)):>12}" for r in results.values()))


def _cell(value) -> str:
    return f"{value:.1f}" if isinstance(value, float) else str(value)


if __name__ == "__main__":
    main()
