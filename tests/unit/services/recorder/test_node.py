"""The recorder service on the in-memory fabric: file naming, announce, counts, shutdown."""

from __future__ import annotations

import threading
from datetime import UTC, datetime
from pathlib import Path

import pytest
from pydantic import ValidationError

from fabric.memory import MemoryBus, MemoryTransport
from fabric.node import Node
from schemas.geometry import Twist2D
from schemas.sim import BaseCommand
from services.recorder import config as recorder_config
from services.recorder import files as recorder_files
from services.recorder.config import RecorderConfig
from services.recorder.node import RecorderService
from services.recorder.replay import summarize
from tests.waiting import wait_for


def test_the_service_records_until_shutdown_and_leaves_a_finished_file(tmp_path: Path) -> None:
    bus = MemoryBus()
    recorder = Node("recorder", "r1", MemoryTransport(bus))
    sim = Node("sim", "r1", MemoryTransport(bus))
    path = tmp_path / "sub" / "run.mcap"  # the directory is created
    thread = threading.Thread(target=RecorderService(recorder, RecorderConfig(path=str(path))).run)
    thread.start()
    wait_for(lambda: recorder.keys.alive("recorder") in bus.tokens)
    for _ in range(10):
        sim.publish(sim.keys.cmd_vel, BaseCommand, twist=Twist2D(linear=1, angular=0))
    sim.transport.publish(sim.keys.cmd_vel, b"[]")
    recorder.shutdown.set()
    thread.join(5)
    assert not thread.is_alive()
    assert not bus.subscribers  # the subscription went with the recorder
    report = summarize(path)
    counts = {c["topic"]: c["count"] for c in report["channels"]}
    assert report["complete"] and counts == {sim.keys.cmd_vel: 10, sim.keys.recording: 1}


def test_default_path_is_named_after_the_utc_start_and_never_reused(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    start = datetime(2026, 12, 14, 22, 40, 1, tzinfo=UTC)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(recorder_files, "default_recording_path",
                        lambda: recorder_config.default_recording_path(start))
    first, first_path = recorder_files.open_recording(RecorderConfig())
    second, second_path = recorder_files.open_recording(RecorderConfig())
    first.close()
    second.close()
    assert first_path == Path("recordings/2026-12-14T22-40-01Z.mcap")
    assert second_path == Path("recordings/2026-12-14T22-40-01Z-1.mcap")
    assert all(summarize(p)["complete"] for p in (first_path, second_path))


def test_a_configured_path_that_exists_is_kept_and_the_next_name_used(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    path.write_bytes(b"the first file, before a crash")
    writer, used = recorder_files.open_recording(RecorderConfig(path=str(path)))
    writer.close()
    assert used == tmp_path / "run-1.mcap" and used.exists()
    assert path.read_bytes() == b"the first file, before a crash"


@pytest.mark.parametrize("fields", [{"flush_interval_s": 0}, {"compression": "gzip"},
                                    {"key": ""}, {"pth": "x.mcap"}])
def test_bad_configuration_is_rejected(fields: dict) -> None:
    with pytest.raises(ValidationError):
        RecorderConfig.model_validate(fields)


def test_default_configuration_records_every_robot() -> None:
    config = RecorderConfig()
    assert config.key == "orchard/**" and config.path is None
    assert config.flush_interval_s == 1.0 and config.compression == "zstd"


