"""`orchard replay` republishes a recording under `replay/` by default, onto its own keys only with
`--into-live` and only where no running fleet owns them, and says so when there is no router."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from schemas.keys import replayed
from schemas.sim import BaseCommand
from services.recorder.writer import RecordingWriter
from tests.conftest import free_port
from tests.e2e.conftest import last_json, orchard
from tests.unit.services.recorder.test_writer import command, encoded

pytestmark = pytest.mark.integration

ROBOT = "replayed"
KEY = f"orchard/{ROBOT}/navigation/cmd_vel"


def _recording(path: Path, count: int = 5) -> Path:
    writer = RecordingWriter.create(path)
    for i in range(count):
        writer.write(KEY, encoded(command(i, 1_000_000_000 + i * 10_000_000)),
                     1_000_000_000 + i * 10_000_000)
    writer.close()
    return path


class _Listener:
    def __init__(self, node, key: str, expected: int = 5) -> None:
        self.sequences: list[int] = []
        self.done = threading.Event()
        node.subscribe(key, BaseCommand, self._on_command)
        self._expected = expected

    def _on_command(self, message: BaseCommand) -> None:
        self.sequences.append(message.header.sequence)
        if len(self.sequences) == self._expected:
            self.done.set()


def test_replay_republishes_every_message_under_the_replay_prefix(tmp_path, zenoh_endpoint,
                                                                  make_node) -> None:
    path = _recording(tmp_path / "r.mcap")
    under_prefix = _Listener(make_node("listener", robot=ROBOT), replayed(KEY))
    live = _Listener(make_node("robot", robot=ROBOT), KEY)
    run = orchard("replay", str(path), "--speed", "10", "--endpoint", zenoh_endpoint, "--json")
    assert run.returncode == 0, run.stderr
    assert last_json(run.stdout) == {"replayed": 5, "prefix": "replay/"}
    assert under_prefix.done.wait(5) and under_prefix.sequences == [0, 1, 2, 3, 4]
    assert live.sequences == [], "a default replay published on the robot's own keys"


def test_into_live_publishes_on_the_recorded_keys_where_no_fleet_owns_them(
        tmp_path, zenoh_endpoint, make_node) -> None:
    path = _recording(tmp_path / "r.mcap")
    live = _Listener(make_node("listener", robot=ROBOT), KEY)
    run = orchard("replay", str(path), "--speed", "10", "--endpoint", zenoh_endpoint,
                  "--into-live", "--json")
    assert run.returncode == 0, run.stderr
    assert last_json(run.stdout) == {"replayed": 5, "prefix": None}
    assert live.done.wait(5) and live.sequences == [0, 1, 2, 3, 4]


def test_into_live_is_refused_where_the_recorded_robot_is_alive(tmp_path, zenoh_endpoint,
                                                                make_node) -> None:
    path = _recording(tmp_path / "r.mcap")
    make_node("sim", robot=ROBOT).announce()  # a fleet of that robot is running here
    live = _Listener(make_node("listener", robot=ROBOT), KEY)
    run = orchard("replay", str(path), "--endpoint", zenoh_endpoint, "--into-live")
    assert run.returncode == 2
    assert "a running fleet owns the recorded keys" in run.stderr
    assert f"orchard/{ROBOT}/sim/alive" in run.stderr
    time.sleep(0.3)
    assert live.sequences == []


def test_replay_without_a_router_or_with_a_bad_file_fails_clearly(tmp_path) -> None:
    path = tmp_path / "r.mcap"
    RecordingWriter.create(path).close()
    run = orchard("replay", str(path), "--endpoint", f"tcp/127.0.0.1:{free_port()}")
    assert run.returncode == 1 and "cannot connect to the router" in run.stderr
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    run = orchard("replay", str(tmp_path / "junk.mcap"), "--summary")
    # the error wraps at the terminal width, even inside a long path (xdist's tmp dirs)
    assert run.returncode == 2 and "junk.mcap" in run.stderr.replace("\n", "")
    assert orchard("replay", str(path), "--speed", "-1").returncode == 2
