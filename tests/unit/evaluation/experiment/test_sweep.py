"""The sweep: finished runs kept, a crash retried once then recorded missing, records written
whole, a stop leaving no record of a run it cut short. Runs here are scripted futures."""

from __future__ import annotations

import json
import threading
from concurrent.futures import Future

from rich.console import Console

from evaluation.experiment.execute import Interrupted
from evaluation.experiment.plan import RunSpec
from evaluation.experiment.sweep import RUNS_DIR, run_sweep

CODE = "f" * 40
SPECS = [RunSpec(seed, "basic", "lane") for seed in (1, 2, 3)]


class Scripted:
    """Each spec's outcomes in turn: "done", "crash", or "stop" (the run interrupted)."""

    def __init__(self, script: dict, stop: threading.Event) -> None:
        self.script, self.stop, self.submitted = script, stop, []

    def submit(self, spec: RunSpec) -> Future:
        self.submitted.append(spec.seed)
        future: Future = Future()
        outcome = self.script.get(spec.seed, ["done"]).pop(0)
        if outcome == "stop":
            self.stop.set()
            future.set_exception(Interrupted())
        else:
            status = "done" if outcome == "done" else "crashed"
            future.set_result({"key": spec.key(CODE), "spec": spec.as_dict(), "code": CODE,
                               "status": status, "wall_seconds": 1.0, "error": "boom",
                               "report": {"harvested": 30, "fruits": 50, "failed_attempts": 1,
                                          "mission_seconds": 300.0}})
        return future

    def close(self) -> None:
        pass


def _sweep(tmp_path, script: dict) -> tuple:
    made: list[Scripted] = []

    def factory(code, stop, work_root, keep):
        made.append(Scripted(script, stop))
        return made[-1]

    outcome = run_sweep(SPECS, tmp_path, CODE, factory, Console(quiet=True),
                        extra={"map": {"thresholds": {"5:3:2@40": 0.5}}})
    return outcome, made[0].submitted


def _records(tmp_path) -> dict:
    return {p.name: json.loads(p.read_text()) for p in (tmp_path / RUNS_DIR).glob("*.json")}


def test_every_run_is_recorded_with_the_extra(tmp_path) -> None:
    outcome, submitted = _sweep(tmp_path, {})
    assert sorted(submitted) == [1, 2, 3] and outcome.done == 3 and not outcome.missing
    records = _records(tmp_path)
    assert len(records) == 3
    assert all(r["map"]["thresholds"] == {"5:3:2@40": 0.5} for r in records.values())


def test_a_second_sweep_keeps_what_finished(tmp_path) -> None:
    _sweep(tmp_path, {})
    outcome, submitted = _sweep(tmp_path, {})
    assert submitted == [] and outcome.kept == 3 and outcome.done == 0


def test_a_crash_is_retried_once_then_recorded_missing_and_rerun_next_time(tmp_path) -> None:
    outcome, submitted = _sweep(tmp_path, {2: ["crash", "crash"], 3: ["crash", "done"]})
    assert sorted(submitted) == [1, 2, 2, 3, 3]
    assert outcome.missing == [SPECS[1].key(CODE)] and outcome.done == 2
    assert _records(tmp_path)[f"{SPECS[1].key(CODE)}.json"]["status"] == "missing"
    outcome, submitted = _sweep(tmp_path, {})
    assert submitted == [2] and outcome.done == 1 and not outcome.missing


def test_a_stop_leaves_no_record_of_the_run_it_cut_and_the_next_sweep_runs_it(tmp_path) -> None:
    outcome, _ = _sweep(tmp_path, {2: ["stop"]})
    assert outcome.interrupted
    names = {p.name for p in (tmp_path / RUNS_DIR).iterdir()}
    assert f"{SPECS[1].key(CODE)}.json" not in names
    assert not [n for n in names if n.endswith(".partial")]
    _, submitted = _sweep(tmp_path, {})
    assert 2 in submitted


def test_a_partial_file_a_kill_left_is_removed(tmp_path) -> None:
    runs = tmp_path / RUNS_DIR
    runs.mkdir()
    (runs / f".{SPECS[0].key(CODE)}.json.partial").write_text('{"key": ')
    _sweep(tmp_path, {})
    assert not list(runs.glob(".*.partial"))
