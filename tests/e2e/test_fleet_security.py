"""`orchard up` as an attacker on the same host meets it: a Zenoh peer with no credentials can
neither move the robot, nor send a goal, nor stop the fleet, nor read the camera; a service's
credentials publish only its own keys; no service listens on a port of its own; and a replay into
the running fleet never moves the robot."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import zenoh

from deploy.access import CLI_USER, auth_dir, find_credentials, service_user
from deploy.client import SupervisorUnreachable, query_status
from fabric.codec import encode
from fabric.config import zenoh_config
from fabric.credentials import Credentials
from fabric.transport import ZenohTransport
from schemas.action import GoalRequest
from schemas.base import Header, Time
from schemas.failure import FailureCode
from schemas.geometry import Twist2D
from schemas.keys import Keys, replayed
from schemas.mission import MissionGoal
from schemas.sim import BaseCommand, BaseState
from services.recorder.writer import RecordingWriter
from tests.conftest import free_port
from tests.e2e.conftest import last_json, orchard
from tests.e2e.fleet_helpers import FLEET_SIZE
from tests.waiting import wait_for

pytestmark = [pytest.mark.e2e, pytest.mark.xdist_group("fleet_security")]  # one fleet, one worker

ROBOT = "husky1"  # the fleet file's
KEYS = Keys(ROBOT)


@dataclass
class RunningFleet:
    endpoint: str
    run_dir: Path
    process: subprocess.Popen
    pids: dict[str, int]

    def credentials(self, user: str) -> Credentials:
        credentials = find_credentials(self.run_dir, self.endpoint, user)
        assert credentials is not None, f"no credentials of {user} in {self.run_dir}"
        return credentials

    def status(self) -> dict[str, int] | None:
        try:
            status = query_status(self.endpoint, ROBOT, timeout=1.0,
                                  credentials=self.credentials(CLI_USER))
        except SupervisorUnreachable:
            return None
        return {s.name: s.pid for s in status.services if s.alive and s.pid}


@pytest.fixture(scope="module")
def fleet(tmp_path_factory) -> Iterator[RunningFleet]:
    """One fleet for the module, as `orchard up` starts it; `orchard down` stops it at the end."""
    cwd = tmp_path_factory.mktemp("secured")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    process = subprocess.Popen(
        [sys.executable, "-m", "cli", "up", "--endpoint", endpoint,
         "--record", str(cwd / "fleet.mcap")], cwd=cwd, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    running = RunningFleet(endpoint, cwd / "run", process, {})
    try:
        def all_alive() -> dict[str, int] | None:
            if find_credentials(running.run_dir, endpoint, CLI_USER) is None:
                return None
            pids = running.status()
            return pids if pids is not None and len(pids) == FLEET_SIZE else None

        running.pids = wait_for(all_alive, 90, "the fleet alive")
        yield running
        down = orchard("down", "--endpoint", endpoint, "--run-dir", str(running.run_dir),
                       timeout=60)
        assert down.returncode == 0, down.stderr
        assert process.wait(30) == 0
        assert not auth_dir(running.run_dir, endpoint).exists()
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            process.wait(30)


class Watch:
    """The robot as the fleet's own CLI credentials see it: every base_state's speed and pose."""

    def __init__(self, fleet: RunningFleet) -> None:
        self.transport = ZenohTransport(zenoh_config(connect=[fleet.endpoint],
                                                     credentials=fleet.credentials(CLI_USER)))
        self._lock = threading.Lock()
        self.states: list[BaseState] = []
        self.transport.subscribe(KEYS.base_state, self._on_state)

    def _on_state(self, _: str, payload: bytes) -> None:
        with self._lock:
            self.states.append(BaseState.model_validate_json(payload))

    def mark(self) -> int:
        wait_for(lambda: self.states, 10, "base_state")
        with self._lock:
            return len(self.states)

    def since(self, mark: int) -> list[BaseState]:
        with self._lock:
            return self.states[mark - 1:]

    def assert_still(self, mark: int) -> None:
        states = self.since(mark)
        assert len(states) > 5, "base_state stopped"
        speeds = {round(s.velocity.linear, 6) for s in states}
        assert speeds == {0.0}, f"the robot moved: speeds {sorted(speeds)}"
        first, last = states[0].pose, states[-1].pose
        assert abs(last.x - first.x) < 0.01 and abs(last.y - first.y) < 0.01, (first, last)

    def close(self) -> None:
        self.transport.close()


@pytest.fixture
def watch(fleet: RunningFleet) -> Iterator[Watch]:
    watch = Watch(fleet)
    yield watch
    watch.close()


def _drive(publish, seconds: float = 1.5) -> None:
    """What the issue's attacker sent: 1 m/s forward, 20 times a second."""
    deadline = time.monotonic() + seconds
    sequence = 0
    while time.monotonic() < deadline:
        command = BaseCommand(header=Header(stamp=Time.now(), source="intruder",
                                            sequence=sequence),
                              twist=Twist2D(linear=1.0, angular=0.0))
        publish(KEYS.cmd_vel, encode(command))
        sequence += 1
        time.sleep(0.05)


def test_an_unauthenticated_peer_can_neither_drive_nor_command_nor_stop_nor_watch(
        fleet: RunningFleet, watch: Watch) -> None:
    with pytest.raises(zenoh.ZError):  # a client without credentials: refused at once
        ZenohTransport(zenoh_config(connect=[fleet.endpoint]))
    # A default Zenoh peer (the attacker) pointed at the router.
    config = zenoh.Config()
    config.insert_json5("connect/endpoints", json.dumps([fleet.endpoint]))
    seen: list[str] = []
    mark = watch.mark()
    with zenoh.open(config) as intruder:
        intruder.declare_subscriber("**", lambda sample: seen.append(str(sample.key_expr)))
        _drive(lambda key, payload: intruder.put(key, payload))
        goal = GoalRequest[MissionGoal](
            header=Header(stamp=Time.now(), source="intruder", sequence=0),
            goal_id="intruder-tour", goal=MissionGoal())
        assert list(intruder.get(KEYS.mission.send_goal, payload=encode(goal),
                                 timeout=2.0)) == []
        assert list(intruder.get(KEYS.fleet_shutdown, payload=b"{}", timeout=2.0)) == []
        assert list(intruder.get(KEYS.camera_capture, payload=b"{}", timeout=2.0)) == []
        assert list(intruder.liveliness().get(KEYS.alive_any, timeout=1.0)) == []
    watch.assert_still(mark)
    read = sorted(set(seen) - {KEYS.cmd_vel})  # a session hears what it publishes itself
    assert read == [], f"the intruder read {read[:5]}"
    assert fleet.status() == fleet.pids, "the fleet did not survive the intruder"


def test_a_services_credentials_publish_only_its_own_keys(fleet: RunningFleet,
                                                          watch: Watch) -> None:
    recorder = ZenohTransport(zenoh_config(
        connect=[fleet.endpoint], credentials=fleet.credentials(service_user("recorder"))))
    mark = watch.mark()
    try:
        _drive(recorder.publish)
        assert [r for r in recorder.query(KEYS.fleet_shutdown, b"{}", 2.0)
                if r.code is not FailureCode.TIMEOUT] == []
    finally:
        recorder.close()
    watch.assert_still(mark)
    assert fleet.status() == fleet.pids


def _goal_body(key: str) -> bytes:
    return encode(GoalRequest[MissionGoal](  # type: ignore[valid-type]
        header=Header(stamp=Time.now(), source="attacker", sequence=0), goal_id="g1",
        goal=MissionGoal()))


def test_only_the_mission_executor_may_send_navigation_goals(fleet: RunningFleet,
                                                             watch: Watch) -> None:
    """The recorder's and the CLI's credentials get no answer from navigation's or the arm's
    action keys: the CLI moves the robot only through a mission goal."""
    mark = watch.mark()
    for user in (service_user("recorder"), CLI_USER):
        transport = ZenohTransport(zenoh_config(connect=[fleet.endpoint],
                                                credentials=fleet.credentials(user)))
        try:
            for key in (KEYS.navigate.send_goal, KEYS.arm.send_goal, KEYS.gripper):
                replies = transport.query(key, _goal_body(key), 2.0)
                assert [r for r in replies if r.code is not FailureCode.TIMEOUT] == [], (user, key)
        finally:
            transport.close()
    wait_for(lambda: len(watch.since(mark)) > 5, 10.0, "base states after the attempts")
    watch.assert_still(mark)


def test_no_planning_service_may_read_ground_truth(fleet: RunningFleet) -> None:
    """The simulator's evaluation keys reach the recorder (the run is evaluated from it) and no
    other service's credentials."""
    heard: dict[str, list[str]] = {}
    opened = []
    for name in ("navigation", "control", "localise", "recorder"):
        transport = ZenohTransport(zenoh_config(
            connect=[fleet.endpoint], credentials=fleet.credentials(service_user(name))))
        opened.append(transport)
        heard[name] = []
        for key in (KEYS.ground_truth, KEYS.base_truth):  # the fruits' and the base's
            # a refused declaration is as good as one that never hears
            with contextlib.suppress(Exception):
                transport.subscribe(key, lambda k, _, n=name: heard[n].append(k))
    try:
        wait_for(lambda: {KEYS.ground_truth, KEYS.base_truth} <= set(heard["recorder"]), 10.0,
                 "both truths at the recorder")
        time.sleep(1.0)  # the simulator publishes them several times a second
    finally:
        for transport in opened:
            transport.close()
    assert heard["navigation"] == [] and heard["control"] == [] and heard["localise"] == []


def test_no_service_listens_on_a_port_of_its_own(fleet: RunningFleet) -> None:
    for name, pid in fleet.pids.items():
        assert _listening(pid) == set(), f"{name} (pid {pid}) listens"
    router_port = int(fleet.endpoint.rsplit(":", 1)[1])
    assert _listening(fleet.process.pid) == {("tcp", router_port)}


def test_no_password_shows_in_a_command_line_or_a_log(fleet: RunningFleet) -> None:
    users = [CLI_USER, *(service_user(name) for name in fleet.pids)]
    passwords = [fleet.credentials(user).password for user in users]
    for name, pid in fleet.pids.items():
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().decode()
        assert not [p for p in passwords if p in cmdline], name
        assert "ORCHARD_CREDENTIALS=" in Path(f"/proc/{pid}/environ").read_bytes().decode()
    for log in (fleet.run_dir / "logs").glob("*.log"):
        assert not [p for p in passwords if p in log.read_text()], log


def test_a_replay_into_the_running_fleet_never_moves_the_robot(fleet: RunningFleet,
                                                               watch: Watch,
                                                               tmp_path) -> None:
    tour = _recorded_drive(tmp_path / "tour.mcap")
    under_prefix: list[bytes] = []
    watch.transport.subscribe(replayed(KEYS.cmd_vel), lambda _, p: under_prefix.append(p))
    mark = watch.mark()
    run = orchard("replay", str(tour), "--endpoint", fleet.endpoint, "--run-dir",
                  str(fleet.run_dir), "--json", timeout=60)
    assert run.returncode == 0, run.stderr
    assert last_json(run.stdout) == {"replayed": 30, "prefix": "replay/"}
    wait_for(lambda: len(under_prefix) == 30, 10, "the replay under replay/")
    live = orchard("replay", str(tour), "--endpoint", fleet.endpoint, "--run-dir",
                   str(fleet.run_dir), "--into-live", timeout=60)
    assert live.returncode == 2 and "running fleet" in live.stderr, live.stderr
    watch.assert_still(mark)
    assert fleet.status() == fleet.pids


def _recorded_drive(path: Path) -> Path:
    """A recording of 1.5 s of driving at 1 m/s, as a tour's recording holds it."""
    start = time.time_ns()
    with RecordingWriter.create(path) as writer:
        for i in range(30):
            stamp = start + i * 50_000_000
            command = BaseCommand(header=Header(stamp=Time.now(), source="navigation",
                                                sequence=i),
                                  twist=Twist2D(linear=1.0, angular=0.0))
            writer.write(KEYS.cmd_vel, encode(command), stamp)
    return path


def _listening(pid: int) -> set[tuple[str, int]]:
    """(protocol, port) of every TCP socket of `pid` in LISTEN and every bound UDP socket."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = set()
    for table in ("tcp", "tcp6", "udp", "udp6"):
        try:
            lines = Path(f"/proc/net/{table}").read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            port, state, inode = int(fields[1].rsplit(":", 1)[1], 16), fields[3], fields[9]
            listening = state == "0A" if table.startswith("tcp") else port != 0
            if inode in inodes and listening:
                found.add((table.rstrip("6"), port))
    return found


def test_the_cli_without_the_fleets_credentials_gets_nothing(fleet: RunningFleet,
                                                             tmp_path) -> None:
    run = orchard("status", "--endpoint", fleet.endpoint, "--run-dir", str(tmp_path), timeout=60)
    assert run.returncode == 1
    assert "no fleet credentials" in run.stderr and "--run-dir" in run.stderr
