"""The sweep: finished runs kept, a crash retried once then recorded missing, records written
whole, a stop leaving no record of a run it cut short. Runs here are scripted futures."""

from __future__ import annotations

import io
import json
import re
import threading
from concurrent.futures import Future
from types import SimpleNamespace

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
        assert self.submitted.count(spec.seed) <= 2, "a run tried more than twice"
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


def _console() -> tuple[Console, io.StringIO]:
    text = io.StringIO()
    return Console(file=text, width=300, force_terminal=False, color_system=None), text


def test_the_sweeps_log_names_each_run_and_its_figures(tmp_path) -> None:
    console, text = _console()
    made = []

    def factory(code, stop, work_root, keep):
        made.append((code, work_root, keep))
        return Scripted({2: ["crash", "crash"], 3: ["crash", "done"]}, stop)

    run_sweep(SPECS, tmp_path, CODE, factory, console, keep_recordings=True)
    assert made == [(CODE, tmp_path / "work", True)]
    log = text.getvalue()
    assert "s1-basic-lane: 30/50 harvested, 1 failed, 300 s of mission in 1 s\n" in log
    assert "s2-basic-lane crashed; retrying once\n" in log
    assert "s2-basic-lane crashed twice: missing\n" in log
    assert "s2-basic-lane: missing\n" in log
    assert "s3-basic-lane crashed; retrying once\n" in log
    assert "s3-basic-lane: 30/50" in log


def test_without_extra_the_record_is_the_runs_own(tmp_path) -> None:
    def factory(code, stop, work_root, keep):
        return Scripted({}, stop)

    outcome = run_sweep(SPECS[:1], tmp_path, CODE, factory, Console(quiet=True))
    (record,) = _records(tmp_path).values()
    assert "map" not in record and record["status"] == "done"
    assert outcome.kept == 0 and not outcome.interrupted and outcome.wall_seconds >= 0


def test_a_crash_after_a_stop_is_not_retried(tmp_path) -> None:
    class Stopping(Scripted):
        def submit(self, spec):
            future = super().submit(spec)
            self.stop.set()
            return future

    made = []

    def factory(code, stop, work_root, keep):
        made.append(Stopping({1: ["crash", "done"]}, stop))
        return made[-1]

    outcome = run_sweep(SPECS[:1], tmp_path, CODE, factory, Console(quiet=True))
    assert made[0].submitted == [1] and outcome.interrupted
    assert outcome.missing == [SPECS[0].key(CODE)]


def test_a_records_status_of_a_file_that_is_not_one_is_none(tmp_path) -> None:
    from evaluation.experiment.sweep import _status

    (tmp_path / "bad.json").write_text("{")
    assert _status(tmp_path / "bad.json") is None and _status(tmp_path / "none.json") is None
    (tmp_path / "ok.json").write_text('{"status": "done"}')
    assert _status(tmp_path / "ok.json") == "done"


def test_a_record_is_written_indented_and_leaves_no_partial(tmp_path) -> None:
    from evaluation.experiment.sweep import write_record

    write_record(tmp_path / "r.json", {"a": [1], "b": "x"})
    assert (tmp_path / "r.json").read_text() == '{\n "a": [\n  1\n ],\n "b": "x"\n}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_what_a_future_ending_badly_records() -> None:
    from evaluation.experiment.sweep import _record

    def failed(exc: BaseException) -> Future:
        future: Future = Future()
        future.set_exception(exc)
        return future

    class TaskCancelledError(Exception):
        pass

    spec = SPECS[0]
    assert _record(failed(Interrupted()), spec, CODE) is None
    assert _record(failed(TaskCancelledError()), spec, CODE) is None
    assert _record(failed(RuntimeError("lost")), spec, CODE) == {
        "key": spec.key(CODE), "spec": spec.as_dict(), "code": CODE, "status": "crashed",
        "error": "RuntimeError: lost"}


def test_a_signal_sets_the_stop_and_the_handlers_come_back() -> None:
    import os
    import signal

    from evaluation.experiment.sweep import _stop_on_signals

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for sig in (signal.SIGINT, signal.SIGTERM):
        stop = threading.Event()
        with _stop_on_signals(stop):
            os.kill(os.getpid(), sig)
            assert stop.wait(5.0)
    assert {s: signal.getsignal(s) for s in before} == before


def test_the_local_pool_runs_each_spec_with_its_arguments(tmp_path, monkeypatch) -> None:
    from evaluation.experiment import sweep

    calls = []
    monkeypatch.setattr(sweep, "run_spec", lambda *args: calls.append(args) or "record")
    stop = threading.Event()
    pool = sweep.local_pool(3)(CODE, stop, tmp_path, True)
    assert pool._pool._max_workers == 3
    assert pool.submit(SPECS[0]).result(timeout=10) == "record"
    pool.close()
    assert calls == [(SPECS[0], CODE, tmp_path, stop, True)]
    assert pool._pool._shutdown


def test_the_progress_bar_counts_the_runs_and_names_the_last(tmp_path) -> None:
    console, text = _console()
    run_sweep(SPECS, tmp_path, CODE, lambda code, stop, root, keep: Scripted({}, stop), console)
    assert re.search(r"^runs ━+ 3/3 .* last: s[123]-basic-lane$", text.getvalue(), re.M)


def test_a_runs_line_is_printed_without_highlighting(tmp_path) -> None:
    text = io.StringIO()
    console = Console(file=text, width=300, force_terminal=True, color_system="standard")
    run_sweep(SPECS[:1], tmp_path, CODE, lambda code, stop, root, keep: Scripted({}, stop),
              console)
    assert "s1-basic-lane: 30/50 harvested, 1 failed, 300 s of mission in 1 s\n" in text.getvalue()


def test_the_sweep_makes_its_directories_and_does_not_keep_recordings_unasked(tmp_path) -> None:
    made = []

    def factory(code, stop, work_root, keep):
        made.append((work_root, keep))
        return Scripted({}, stop)

    out = tmp_path / "a" / "b"
    outcome = run_sweep(SPECS[:1], out, CODE, factory, Console(quiet=True))
    assert made == [(out / "work", False)] and outcome.done == 1
    assert (out / RUNS_DIR / f"{SPECS[0].key(CODE)}.json").exists()


def test_every_partial_file_is_removed_not_only_those_rewritten(tmp_path) -> None:
    runs = tmp_path / RUNS_DIR
    runs.mkdir()
    (runs / ".gone-run.json.partial").write_text('{"key": ')
    _sweep(tmp_path, {})
    assert sorted(p.name for p in runs.iterdir()) == sorted(
        f"{s.key(CODE)}.json" for s in SPECS)


def test_the_sweeps_wall_time_is_its_clocks_difference(tmp_path, monkeypatch) -> None:
    from evaluation.experiment import sweep

    monkeypatch.setattr(sweep, "time", SimpleNamespace(monotonic=iter([100.0, 103.5]).__next__))
    outcome, _ = _sweep(tmp_path, {})
    assert outcome.wall_seconds == 3.5


class Failing(Scripted):
    """A runner whose futures raise (a task the cluster lost) for the seeds in `failing`."""

    def __init__(self, failing: dict, stop: threading.Event) -> None:
        super().__init__({}, stop)
        self.failing = failing

    def submit(self, spec: RunSpec) -> Future:
        if not self.failing.get(spec.seed):
            return super().submit(spec)
        self.submitted.append(spec.seed)
        self.failing[spec.seed] -= 1
        future: Future = Future()
        future.set_exception(RuntimeError("node lost"))
        return future


def test_a_future_that_raises_is_a_crash_retried_once(tmp_path) -> None:
    made = []

    def factory(code, stop, work_root, keep):
        made.append(Failing({1: 2, 2: 1}, stop))
        return made[-1]

    outcome = run_sweep(SPECS, tmp_path, CODE, factory, Console(quiet=True))
    assert sorted(made[0].submitted) == [1, 1, 2, 2, 3]
    assert outcome.missing == [SPECS[0].key(CODE)] and outcome.done == 2
    record = _records(tmp_path)[f"{SPECS[0].key(CODE)}.json"]
    assert record == {"key": SPECS[0].key(CODE), "spec": SPECS[0].as_dict(), "code": CODE,
                      "status": "missing", "error": "RuntimeError: node lost"}


def test_a_signal_during_the_sweep_stops_it(tmp_path) -> None:
    import os
    import signal

    class Signalling(Scripted):
        def submit(self, spec):
            if spec.seed == 2:
                os.kill(os.getpid(), signal.SIGTERM)
            return super().submit(spec)

    made = []

    def factory(code, stop, work_root, keep):
        made.append(Signalling({1: ["crash", "done"]}, stop))
        return made[-1]

    outcome = run_sweep(SPECS, tmp_path, CODE, factory, Console(quiet=True))
    assert outcome.interrupted and made[0].stop.is_set()
    assert made[0].submitted.count(1) == 1  # its crash is not retried after the stop


def test_runs_that_finish_later_are_waited_for(tmp_path) -> None:
    class Later(Scripted):
        def submit(self, spec):
            future: Future = Future()
            done = super().submit(spec)
            threading.Timer(0.05 * spec.seed, lambda: future.set_result(done.result())).start()
            return future

    outcome = run_sweep(SPECS, tmp_path, CODE, lambda code, stop, root, keep: Later({}, stop),
                        Console(quiet=True))
    assert outcome.done == 3 and len(_records(tmp_path)) == 3


def test_a_cancel_by_any_name_ray_gives_it_is_no_record() -> None:
    from evaluation.experiment.sweep import _record

    class KeyboardInterrupt(Exception):
        pass

    future: Future = Future()
    future.set_exception(KeyboardInterrupt())
    assert _record(future, SPECS[0], CODE) is None


def test_the_local_pools_threads_are_named_and_it_closes_cancelling_the_queue(
        tmp_path, monkeypatch) -> None:
    from evaluation.experiment import sweep

    release, names = threading.Event(), []

    def run(spec, *args):
        names.append(threading.current_thread().name)
        release.wait(10)
        return spec.seed

    monkeypatch.setattr(sweep, "run_spec", run)
    pool = sweep.LocalPool(1, CODE, threading.Event(), tmp_path, False)
    first, queued = pool.submit(SPECS[0]), pool.submit(SPECS[1])
    cancelled = threading.Event()
    queued.add_done_callback(lambda _: cancelled.set())
    closed = []
    closer = threading.Thread(target=lambda: (pool.close(), closed.append(first.done())))
    closer.start()
    assert cancelled.wait(10)
    assert queued.cancelled() and not first.done()
    release.set()
    closer.join(10)
    assert closed == [True] and first.result() == 1
    assert names == ["run_0"]
