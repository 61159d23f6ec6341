"""One run: its world generated, its mission in an `orchard demo` process of its own (its own
free router port, robot name, run directory and state file), its judged report read back. The
maps are shared read-only (built before any run starts). A run records MCAP only when asked
(`--keep-recordings`): its judged report is its record, and the recorder costs about a tenth
of a mission's CPU.

The demo process dies with the thread that started it (Linux's parent-death signal): a killed
experiment, or a Ray worker gone, leaves no fleet running.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from deploy.fleet import default_fleet_path, load_fleet
from evaluation.experiment.plan import RunSpec
from services.sim.worldgen import generate_world

RUN_TIMEOUT_S = 1800.0  # a mission that has not ended by then is stuck: a crash
STOP_GRACE_S = 30.0  # a demo told to stop cancels its mission and stops its fleet in this
LOG_TAIL = 2000
_PR_SET_PDEATHSIG = 1


class Interrupted(Exception):
    """The run was stopped from outside (SIGTERM, Ctrl-C, a Ray cancel): no record."""


def robot_name(key: str) -> str:
    """A robot id of the run's own, so no two fleets share keys even on one fabric."""
    return "x" + hashlib.sha256(key.encode()).hexdigest()[:10]


def run_spec(spec: RunSpec, code: str, work_root: Path, stop: threading.Event | None = None,
             keep_recording: bool = False, timeout_s: float = RUN_TIMEOUT_S) -> dict:
    """Run `spec` and return its record: status `done` with the demo's report, or `crashed`
    with the end of its log. Raises Interrupted if `stop` is set first."""
    if stop is not None and stop.is_set():
        raise Interrupted
    key = spec.key(code)
    work = Path(work_root) / key
    shutil.rmtree(work, ignore_errors=True)  # what an interrupted try left
    work.mkdir(parents=True)
    world = work / "world.json"
    world.write_text(generate_world(spec.seed).model_dump_json())
    command = [sys.executable, "-m", "cli", "demo", *spec.demo_args(), "--world", str(world),
               "--run-dir", str(work / "run"), "--robot", robot_name(key), "--json"]
    if keep_recording:
        command += ["--record", str(work / "run.mcap")]
    else:  # the judged report is the run's record: no MCAP written only to be deleted
        command += ["--fleet", str(_fleet_without_recorder(work))]
    started = time.monotonic()
    with (work / "demo.log").open("wb") as log:
        exit_code, stdout = _run(command, work, log, stop, timeout_s)
    record = {"key": key, "spec": spec.as_dict(), "code": code, "host": socket.gethostname(),
              "exit_code": exit_code, "wall_seconds": round(time.monotonic() - started, 2)}
    report = _last_json_line(stdout)
    if report is not None and exit_code in (0, 1) and "harvested" in report:
        # 1: the mission ran but some stop's harvest was not done: a result, not a crash
        record |= {"status": "done", "report": report}
    else:
        tail = (work / "demo.log").read_bytes()[-LOG_TAIL:].decode(errors="replace")
        record |= {"status": "crashed", "error": f"exit {exit_code}: {tail}"}
    return record


def _fleet_without_recorder(work: Path) -> Path:
    """The default fleet file with its recorder disabled (the file's own switch)."""
    text = default_fleet_path().read_text()
    section = "[services.recorder]\n"
    if section not in text:
        raise RuntimeError(f"{default_fleet_path()} has no {section.strip()} section")
    path = work / "fleet.toml"
    path.write_text(text.replace(section, section + "enabled = false\n", 1))
    fleet = load_fleet(path)  # the file's own checks, and that the switch took
    if "recorder" in fleet.enabled_services():
        raise RuntimeError(f"{path}: the recorder is still enabled")
    return path


def _run(command: list[str], cwd: Path, log, stop: threading.Event | None,
         timeout_s: float) -> tuple[int | None, str]:
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=log, cwd=cwd,
                               preexec_fn=_die_with_parent, start_new_session=True)
    output: list[bytes] = []
    stream = process.stdout
    assert stream is not None  # stdout=PIPE
    reader = threading.Thread(target=lambda: output.append(stream.read()), daemon=True)
    reader.start()
    deadline = time.monotonic() + timeout_s
    try:
        while process.poll() is None:
            if stop is not None and stop.is_set():
                raise Interrupted
            if time.monotonic() > deadline:
                _stop(process)
                _reap(cwd)
                break
            time.sleep(0.2)
    finally:  # Interrupted, or a KeyboardInterrupt a Ray cancel raises here
        if process.poll() is None:
            _stop(process)
            _reap(cwd)
    reader.join(timeout=5.0)
    return process.returncode, b"".join(output).decode(errors="replace")


def _stop(process: subprocess.Popen) -> None:
    """SIGTERM: the demo cancels its mission and stops its fleet; then SIGKILL to its group."""
    process.send_signal(signal.SIGTERM)
    try:
        process.wait(STOP_GRACE_S)
    except subprocess.TimeoutExpired:
        _kill_group(process.pid)
        process.wait()


def _reap(work: Path) -> None:
    """Every process still running for this run (a service the demo started, named by the
    run's directory in its command line: one stopped while the fleet was starting may not have
    noticed its supervisor gone yet) is told to stop, then killed."""
    mine = _running_under(work)
    for pid in mine:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE_S
    while mine and time.monotonic() < deadline:
        time.sleep(0.2)
        mine = _running_under(work)
    for pid in mine:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)


def _running_under(work: Path) -> list[int]:
    needle = str(work).encode() + b"/"
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if needle in (entry / "cmdline").read_bytes():
                pids.append(int(entry.name))
        except OSError:  # gone meanwhile, or not ours to read
            continue
    return pids


def _kill_group(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pid, signal.SIGKILL)


def _die_with_parent() -> None:
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)


def _last_json_line(stdout: str) -> dict | None:
    for line in reversed(stdout.strip().splitlines()):
        try:
            value = json.loads(line)
        except ValueError:
            continue
        return value if isinstance(value, dict) else None
    return None
