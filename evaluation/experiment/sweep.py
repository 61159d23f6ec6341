"""Runs fanned out: N at once on this machine (threads, each minding one `orchard demo`
process) or as tasks on a Ray cluster; finished runs kept and never rerun (keyed by spec and
code); a crashed run retried once and then recorded as missing; SIGTERM or Ctrl-C stops every
running fleet and leaves no half-written file.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from evaluation.experiment.execute import Interrupted, run_spec
from evaluation.experiment.plan import RunSpec

RUNS_DIR = "runs"
WORK_DIR = "work"
TRIES = 2  # a crashed run is retried once


@dataclass
class SweepOutcome:
    done: int  # finished in this sweep
    kept: int  # finished before, kept
    missing: list[str]  # crashed twice
    interrupted: bool
    wall_seconds: float


class Runner(Protocol):
    """Where runs go: `submit(spec)` starts one and returns its future; `close()` after."""

    def submit(self, spec: RunSpec) -> Future: ...

    def close(self) -> None: ...


RunnerFactory = Callable[[str, threading.Event, Path, bool], Runner]


def run_sweep(specs: list[RunSpec], out: Path, code: str, runner: RunnerFactory,
              console: Console, keep_recordings: bool = False,
              extra: dict | None = None) -> SweepOutcome:
    """Run every spec not finished in `out/runs` already; `runner(code, stop, work_root,
    keep_recordings)` says where; `extra` goes into every record (the map's thresholds)."""
    runs = Path(out) / RUNS_DIR
    runs.mkdir(parents=True, exist_ok=True)
    for partial in runs.glob(".*.partial"):
        partial.unlink()  # a write a kill cut short (the file it was for was never replaced)
    finished = {p.stem for p in runs.glob("*.json") if _status(p) == "done"}
    todo = [s for s in specs if s.key(code) not in finished]
    started, stop = time.monotonic(), threading.Event()
    missing: list[str] = []
    with _stop_on_signals(stop), _progress(console, len(todo)) as advance:
        where = runner(code, stop, Path(out) / WORK_DIR, keep_recordings)
        try:
            tries = dict.fromkeys(todo, 1)
            pending = {where.submit(s): s for s in todo}
            while pending:
                ready, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                for future in ready:
                    spec = pending.pop(future)
                    record = _record(future, spec, code)
                    if record is None:  # stopped from outside
                        continue
                    if record["status"] == "crashed" and tries[spec] < TRIES \
                            and not stop.is_set():
                        tries[spec] += 1
                        console.print(f"[yellow]{spec.name()} crashed; retrying once[/]")
                        pending[where.submit(spec)] = spec
                        continue
                    if record["status"] == "crashed":
                        record["status"] = "missing"
                        missing.append(record["key"])
                        console.print(f"[red]{spec.name()} crashed twice: missing[/]")
                    write_record(runs / f"{record['key']}.json", record | (extra or {}))
                    console.print(_line(spec, record), highlight=False)
                    advance(spec.name())
        finally:
            where.close()
    done = sum(1 for s in todo if _status(runs / f"{s.key(code)}.json") == "done")
    return SweepOutcome(done=done, kept=len(specs) - len(todo), missing=missing,
                        interrupted=stop.is_set(), wall_seconds=time.monotonic() - started)


class LocalPool:
    """`workers` runs at once on this machine, a thread minding each."""

    def __init__(self, workers: int, code: str, stop: threading.Event, work_root: Path,
                 keep: bool) -> None:
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="run")
        self._args = (code, work_root, stop, keep)

    def submit(self, spec: RunSpec) -> Future:
        return self._pool.submit(run_spec, spec, *self._args)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def local_pool(workers: int) -> RunnerFactory:
    return lambda code, stop, work_root, keep: LocalPool(workers, code, stop, work_root, keep)


def _line(spec: RunSpec, record: dict) -> str:
    """One line a finished run, for a log as much as for a terminal."""
    if record["status"] != "done":
        return f"{spec.name()}: {record['status']}"
    report = record["report"]
    return (f"{spec.name()}: {report['harvested']}/{report['fruits']} harvested, "
            f"{report['failed_attempts']} failed, {report['mission_seconds']:.0f} s of mission "
            f"in {record['wall_seconds']:.0f} s")


def _record(future: Future, spec: RunSpec, code: str) -> dict | None:
    try:
        return future.result()
    except Interrupted:
        return None
    except Exception as exc:  # a task the cluster lost, a cancel, a bug in the runner
        if type(exc).__name__ in {"TaskCancelledError", "KeyboardInterrupt"}:
            return None
        return {"key": spec.key(code), "spec": spec.as_dict(), "code": code,
                "status": "crashed", "error": f"{type(exc).__name__}: {exc}"}


def write_record(path: Path, record: dict) -> None:
    """Atomically: a temporary file beside it, then `os.replace`; never half a file."""
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(json.dumps(record, indent=1))
    os.replace(partial, path)


def _status(path: Path) -> str | None:
    try:
        return json.loads(path.read_text()).get("status")
    except (OSError, ValueError):
        return None


@contextmanager
def _stop_on_signals(stop: threading.Event) -> Iterator[None]:
    """SIGTERM and SIGINT set `stop`: every run stops its fleet and no new one starts."""
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextmanager
def _progress(console: Console, total: int) -> Iterator[Callable[[str], None]]:
    columns = (TextColumn("runs"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("left"), TimeRemainingColumn(), TextColumn("{task.description}"))
    with Progress(*columns, console=console, transient=False) as progress:
        task = progress.add_task("", total=total)
        yield lambda name: progress.update(task, advance=1, description=f"last: {name}")
