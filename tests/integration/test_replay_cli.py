"""`orchard replay` republishes a recording onto a live fabric, and says so when there is none."""

from __future__ import annotations

import threading

import pytest

from schemas.sim import BaseCommand
from services.recorder.writer import RecordingWriter
from tests.conftest import free_port
from tests.e2e.conftest import last_json, orchard
from tests.unit.services.recorder.test_writer import command, encoded

pytestmark = pytest.mark.integration


def test_replay_republishes_every_message_on_its_key(tmp_path, zenoh_endpoint, make_node) -> None:
    path = tmp_path / "r.mcap"
    writer = RecordingWriter.create(path)
    key = "orchard/replayed/navigation/cmd_vel"
    for i in range(5):
        writer.write(key, encoded(command(i, 1_000_000_000 + i * 10_000_000)),
                     1_000_000_000 + i * 10_000_000)
    writer.close()

    listener = make_node("listener", robot="replayed")
    got: list[int] = []
    done = threading.Event()
    listener.subscribe(key, BaseCommand, lambda m: (got.append(m.header.sequence),
                                                    len(got) == 5 and done.set()))
    run = orchard("replay", str(path), "--speed", "10", "--endpoint", zenoh_endpoint, "--json")
    assert run.returncode == 0, run.stderr
    assert last_json(run.stdout) == {"replayed": 5}
    assert done.wait(5) and got == [0, 1, 2, 3, 4]


def test_replay_without_a_router_or_with_a_bad_file_fails_clearly(tmp_path) -> None:
    path = tmp_path / "r.mcap"
    RecordingWriter.create(path).close()
    run = orchard("replay", str(path), "--endpoint", f"tcp/127.0.0.1:{free_port()}")
    assert run.returncode == 1 and "no Zenoh router" in run.stderr
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    run = orchard("replay", str(tmp_path / "junk.mcap"), "--summary")
    assert run.returncode == 2 and "junk.mcap" in run.stderr
    assert orchard("replay", str(path), "--speed", "-1").returncode == 2
