"""One run's pure parts: the demo's command line, the record made of what it printed, the fleet
file without the recorder, and the process minding with small stand-in processes (a Python
one-liner, never a fleet)."""

from __future__ import annotations

import ctypes
import hashlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from types import SimpleNamespace

import pytest

from deploy.fleet import load_fleet
from evaluation.experiment import execute
from evaluation.experiment.execute import (
    Interrupted,
    _fleet_without_recorder,
    _kill_group,
    _last_json_line,
    _reap,
    _run,
    _running_under,
    robot_name,
    run_spec,
)
from evaluation.experiment.plan import RunSpec

CODE = "d" * 40
SPEC = RunSpec(3, "basic", "lane")


class _World:
    def __init__(self, seed: int) -> None:
        self.seed = seed

    def model_dump_json(self) -> str:
        return f'{{"seed": {self.seed}}}'


def _fake_demo(monkeypatch, exit_code, stdout: str, log: bytes = b"") -> list:
    calls = []

    def run(command, cwd, handle, stop, timeout_s):
        calls.append((command, cwd, stop, timeout_s))
        handle.write(log)
        return exit_code, stdout

    monkeypatch.setattr(execute, "_run", run)
    monkeypatch.setattr(execute, "generate_world", _World)
    return calls


def test_a_robot_name_is_the_keys_digest() -> None:
    assert robot_name("k") == "x" + hashlib.sha256(b"k").hexdigest()[:10]
    assert len(robot_name("other")) == 11


def test_the_demos_command_line_without_a_recording(tmp_path, monkeypatch) -> None:
    calls = _fake_demo(monkeypatch, 0, '{"harvested": 3}\n')
    stop = threading.Event()
    assert run_spec(SPEC, CODE, tmp_path, stop, timeout_s=12.0)["status"] == "done"
    work = tmp_path / SPEC.key(CODE)
    ((command, cwd, given_stop, timeout_s),) = calls
    assert command == [sys.executable, "-m", "cli", "demo", "--system", "basic", "--sides",
                       "lane", "--world", str(work / "world.json"), "--run-dir",
                       str(work / "run"), "--robot", robot_name(SPEC.key(CODE)), "--json",
                       "--fleet", str(work / "fleet.toml")]
    assert cwd == work and given_stop is stop and timeout_s == 12.0
    assert (work / "world.json").read_text() == '{"seed": 3}'


def test_the_demos_command_line_with_a_recording(tmp_path, monkeypatch) -> None:
    calls = _fake_demo(monkeypatch, 0, '{"harvested": 3}\n')
    run_spec(SPEC, CODE, tmp_path, keep_recording=True)
    work = tmp_path / SPEC.key(CODE)
    command = calls[0][0]
    assert command[-3:] == ["--json", "--record", str(work / "run.mcap")]
    assert "--fleet" not in command and calls[0][3] == execute.RUN_TIMEOUT_S


def test_a_finished_demo_is_a_done_record(tmp_path, monkeypatch) -> None:
    _fake_demo(monkeypatch, 1, 'log line\n{"harvested": 3, "fruits": 9}\n')
    (tmp_path / SPEC.key(CODE)).mkdir()
    (tmp_path / SPEC.key(CODE) / "left.txt").write_text("an earlier try")
    record = run_spec(SPEC, CODE, tmp_path)
    assert record["status"] == "done" and record["report"] == {"harvested": 3, "fruits": 9}
    assert record["key"] == SPEC.key(CODE) and record["spec"] == SPEC.as_dict()
    assert record["code"] == CODE and record["host"] == socket.gethostname()
    assert record["exit_code"] == 1 and 0 <= record["wall_seconds"] < 60
    assert "error" not in record
    assert not (tmp_path / SPEC.key(CODE) / "left.txt").exists()


@pytest.mark.parametrize(("exit_code", "stdout"), [
    (2, '{"harvested": 3}\n'), (None, '{"harvested": 3}\n'), (0, '{"fruits": 9}\n'),
    (0, "no report\n")])
def test_a_demo_that_failed_is_a_crash_with_its_logs_end(tmp_path, monkeypatch, exit_code,
                                                        stdout) -> None:
    log = b"a" * 100 + b"b" * execute.LOG_TAIL
    _fake_demo(monkeypatch, exit_code, stdout, log)
    record = run_spec(SPEC, CODE, tmp_path)
    assert record["status"] == "crashed" and "report" not in record
    assert record["error"] == f"exit {exit_code}: " + "b" * execute.LOG_TAIL


def test_a_stop_before_the_run_starts_nothing(tmp_path, monkeypatch) -> None:
    calls = _fake_demo(monkeypatch, 0, "")
    stop = threading.Event()
    stop.set()
    with pytest.raises(Interrupted):
        run_spec(SPEC, CODE, tmp_path, stop)
    assert calls == [] and not list(tmp_path.iterdir())


def test_the_fleet_file_without_its_recorder(tmp_path) -> None:
    path = _fleet_without_recorder(tmp_path)
    assert path == tmp_path / "fleet.toml"
    assert "[services.recorder]\nenabled = false\n" in path.read_text()
    fleet = load_fleet(path)
    assert "recorder" not in fleet.enabled_services() and fleet.enabled_services()


def test_a_fleet_file_without_a_recorder_section_is_refused(tmp_path, monkeypatch) -> None:
    other = tmp_path / "other.toml"
    other.write_text("[services.x]\nmodule = 'x'\n")
    monkeypatch.setattr(execute, "default_fleet_path", lambda: other)
    with pytest.raises(RuntimeError, match=r"other\.toml has no \[services\.recorder\] section"):
        _fleet_without_recorder(tmp_path)


def test_the_last_json_object_printed_is_the_report() -> None:
    assert _last_json_line('{"a": 1}\n{"b": 2}\nnot json\n\n') == {"b": 2}
    assert _last_json_line('{"a": 1}\n[1, 2]\n') is None
    assert _last_json_line("") is None and _last_json_line("nothing\n") is None


def _python(code: str, *args: str) -> list[str]:
    return [sys.executable, "-c", code, *args]


def test_a_process_run_to_its_end_gives_its_exit_and_output(tmp_path) -> None:
    with (tmp_path / "log").open("wb") as log:
        exit_code, stdout = _run(_python("import sys; print('out'); sys.stderr.write('err');"
                                         " sys.exit(3)"), tmp_path, log, None, 60.0)
    assert (exit_code, stdout) == (3, "out\n")
    assert (tmp_path / "log").read_bytes() == b"err"


def test_a_process_past_its_time_is_stopped(tmp_path) -> None:
    with (tmp_path / "log").open("wb") as log:
        exit_code, _ = _run(_python("import time; time.sleep(60)"), tmp_path, log, None, 0.5)
    assert exit_code == -signal.SIGTERM


def test_a_stop_interrupts_the_run_and_stops_the_process(tmp_path) -> None:
    stop = threading.Event()
    stop.set()
    with (tmp_path / "log").open("wb") as log, pytest.raises(Interrupted):
        _run(_python("import time; time.sleep(60)", str(tmp_path / "marker")), tmp_path, log,
             stop, 60.0)
    assert _running_under(tmp_path) == []


def test_the_demo_is_told_to_die_with_its_parent(tmp_path) -> None:
    code = ("import ctypes; v = ctypes.c_int(); "
            "ctypes.CDLL('libc.so.6').prctl(2, ctypes.byref(v)); print(v.value)")
    with (tmp_path / "log").open("wb") as log:
        exit_code, stdout = _run(_python(code), tmp_path, log, None, 60.0)
    assert (exit_code, stdout.strip()) == (0, str(int(signal.SIGTERM)))


def _sleeper(tmp_path, ignore_term: bool = False) -> subprocess.Popen:
    code = ("import signal, sys, time\n"
            + ("signal.signal(signal.SIGTERM, signal.SIG_IGN)\n" if ignore_term else "")
            + "print('ready', flush=True)\ntime.sleep(60)")
    process = subprocess.Popen(_python(code, str(tmp_path / "run" / "x")),
                               stdout=subprocess.PIPE, start_new_session=True)
    assert process.stdout.readline() == b"ready\n"
    return process


def test_the_processes_of_a_run_are_found_by_its_directory(tmp_path) -> None:
    process = _sleeper(tmp_path)
    try:
        assert _running_under(tmp_path) == [process.pid]
        assert _running_under(tmp_path / "run" / "x") == []  # the path and a slash after it
    finally:
        process.kill()
        process.wait()


def test_a_runs_leftover_processes_are_told_to_stop(tmp_path) -> None:
    process = _sleeper(tmp_path)
    _reap(tmp_path)
    assert process.wait(10) == -signal.SIGTERM


def test_a_leftover_that_ignores_the_stop_is_killed(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(execute, "STOP_GRACE_S", 0.5)
    process = _sleeper(tmp_path, ignore_term=True)
    started = time.monotonic()
    _reap(tmp_path)
    assert process.wait(10) == -signal.SIGKILL and time.monotonic() - started >= 0.5


def test_a_demo_that_ignores_the_stop_has_its_group_killed(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(execute, "STOP_GRACE_S", 0.5)
    process = _sleeper(tmp_path, ignore_term=True)
    execute._stop(process)
    assert process.returncode == -signal.SIGKILL


def test_killing_a_group_gone_already_is_quiet(tmp_path) -> None:
    process = _sleeper(tmp_path)
    _kill_group(process.pid)
    assert process.wait(10) == -signal.SIGKILL
    _kill_group(process.pid)  # no such group any more


def test_a_run_under_a_new_work_root_makes_it(tmp_path, monkeypatch) -> None:
    _fake_demo(monkeypatch, 0, '{"harvested": 3}\n')
    record = run_spec(SPEC, CODE, tmp_path / "new" / "root")
    assert record["status"] == "done"
    assert (tmp_path / "new" / "root" / SPEC.key(CODE) / "world.json").exists()


def test_a_runs_wall_time_is_its_clocks_difference_to_the_hundredth(tmp_path,
                                                                   monkeypatch) -> None:
    _fake_demo(monkeypatch, 0, '{"harvested": 3}\n')
    monkeypatch.setattr(execute, "time", SimpleNamespace(
        monotonic=iter([10.0, 13.14159]).__next__))
    assert run_spec(SPEC, CODE, tmp_path)["wall_seconds"] == 3.14


def test_a_crash_record_names_its_run_and_its_log_undecodable_bytes_replaced(
        tmp_path, monkeypatch) -> None:
    _fake_demo(monkeypatch, 2, "", b"bad \xff byte")
    record = run_spec(SPEC, CODE, tmp_path)
    assert record["key"] == SPEC.key(CODE) and record["exit_code"] == 2
    assert record["code"] == CODE and record["spec"] == SPEC.as_dict()
    assert record["error"] == "exit 2: bad \ufffd byte"


def test_a_fleet_file_whose_recorder_stays_enabled_is_refused(tmp_path, monkeypatch) -> None:
    class Fleet:
        @staticmethod
        def enabled_services() -> list[str]:
            return ["recorder", "harvest"]

    monkeypatch.setattr(execute, "load_fleet", lambda path: Fleet())
    with pytest.raises(RuntimeError, match=r"fleet\.toml: the recorder is still enabled$"):
        _fleet_without_recorder(tmp_path)


def test_the_parent_death_signal_is_sigterm() -> None:
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    before = ctypes.c_int()
    libc.prctl(2, ctypes.byref(before))  # PR_GET_PDEATHSIG
    try:
        execute._die_with_parent()
        now = ctypes.c_int()
        libc.prctl(2, ctypes.byref(now))
        assert now.value == signal.SIGTERM
    finally:
        libc.prctl(1, before.value)  # PR_SET_PDEATHSIG back as it was


def test_the_demo_runs_in_the_runs_directory_as_a_session_of_its_own(tmp_path) -> None:
    code = "import os; print(os.getcwd()); print(os.getsid(0) == os.getpid())"
    with (tmp_path / "log").open("wb") as log:
        exit_code, stdout = _run(_python(code), tmp_path, log, None, 60.0)
    assert exit_code == 0 and stdout.splitlines() == [str(tmp_path), "True"]


def test_the_demos_undecodable_output_is_replaced(tmp_path) -> None:
    code = "import sys; sys.stdout.buffer.write(b'a\\xffb\\n')"
    with (tmp_path / "log").open("wb") as log:
        assert _run(_python(code), tmp_path, log, None, 60.0) == (0, "a\ufffdb\n")


_SPAWNS = ("import subprocess, sys, time\n"
           "subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)', sys.argv[1]],"
           " start_new_session=True)\n"
           "print('ready', flush=True)\ntime.sleep(60)")


def _left_after(tmp_path, stop, timeout_s) -> list[int]:
    marker = str(tmp_path / "service")
    try:
        with (tmp_path / "log").open("wb") as log:
            _run(_python(_SPAWNS, marker), tmp_path, log, stop, timeout_s)
    except Interrupted:
        pass
    left = _running_under(tmp_path)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    return left


def test_a_run_past_its_time_leaves_no_process_of_its_own(tmp_path) -> None:
    assert _left_after(tmp_path, None, 1.0) == []


def test_a_stopped_run_leaves_no_process_of_its_own(tmp_path) -> None:
    stop = threading.Event()
    threading.Timer(1.0, stop.set).start()
    assert _left_after(tmp_path, stop, 60.0) == []
