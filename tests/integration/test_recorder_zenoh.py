"""The recorder over real Zenoh: in a thread and as a process stopped by a signal."""

from __future__ import annotations

import json
import logging
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from fabric.node import Node
from schemas.base import Time
from schemas.geometry import FrameTransform, Quaternion, Twist2D, Vector3
from schemas.sim import BaseCommand, CameraRequest, Clock, FrameTransforms, GripperResponse
from services.recorder.config import RecorderConfig
from services.recorder.node import RecorderService
from services.recorder.replay import RecordingError, replay, summarize

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
MESSAGES = 25


def test_recorder_records_every_robot_and_finishes_the_file(make_node, tmp_path: Path,
                                                            caplog) -> None:
    caplog.set_level(logging.INFO, logger="services.recorder")
    recorder, sim, other = make_node("recorder"), make_node("sim"), make_node("sim", "other")
    path = tmp_path / "run.mcap"
    config = RecorderConfig(path=str(path), flush_interval_s=0.05)
    thread = threading.Thread(target=RecorderService(recorder, config).run, name="recorder-run")
    thread.start()
    try:
        _wait_alive(sim, sim.keys.alive("recorder"))
        sim.announce()  # a liveliness token under orchard/**: not a sample, never recorded
        sim.serve(sim.keys.gripper, CameraRequest,
                  lambda _: GripperResponse(header=sim.header(sim.keys.gripper), ok=True))
        _wait_recorded(path, sim.keys.clock, lambda: _publish_clock(sim))
        for _ in range(MESSAGES):
            sim.publish(sim.keys.cmd_vel, BaseCommand, twist=Twist2D(linear=0.2, angular=0))
            other.publish(other.keys.tf, FrameTransforms, transforms=[_transform()])
        other.request(sim.keys.gripper, CameraRequest(), GripperResponse)  # a query: not a sample
        _wait_recorded(path, other.keys.tf, lambda: None, MESSAGES)
        _wait_recorded(path, sim.keys.cmd_vel, lambda: None, MESSAGES)
    finally:
        recorder.shutdown.set()
        thread.join(10)
    assert not thread.is_alive()
    report = summarize(path)
    counts = {c["topic"]: c["count"] for c in report["channels"]}
    assert report["complete"]
    assert counts[sim.keys.cmd_vel] == MESSAGES and counts[other.keys.tf] == MESSAGES
    # the recorder's own RecordingStarted is a publication like any other
    assert set(counts) == {sim.keys.clock, sim.keys.cmd_vel, other.keys.tf, sim.keys.recording}
    assert counts[sim.keys.recording] == 1
    schemas = {c["topic"]: c["schema"] for c in report["channels"]}
    assert schemas[other.keys.tf] == "foxglove.FrameTransforms"
    assert f"recording orchard/** to {path}" in caplog.text
    assert f"wrote {report['message_count']} messages on 4 keys to {path}" in caplog.text


@pytest.mark.parametrize("stop_signal", [signal.SIGTERM, signal.SIGINT])
def test_recorder_process_finishes_its_file_on_a_signal(make_node, zenoh_endpoint: str,
                                                        tmp_path: Path, stop_signal) -> None:
    path = tmp_path / "run.mcap"
    log_path = tmp_path / "recorder.log"
    sim = make_node("sim")
    config = {"path": str(path), "flush_interval_s": 0.05}
    with log_path.open("w") as log_file:
        process = subprocess.Popen(
            [sys.executable, "-m", "services.recorder", "--connect", zenoh_endpoint,
             "--robot", "test", "--config-json", json.dumps(config)],
            cwd=REPO, stdout=log_file, stderr=subprocess.STDOUT)
    try:
        _wait_alive(sim, sim.keys.alive("recorder"), timeout=30)
        _wait_recorded(path, sim.keys.clock, lambda: _publish_clock(sim))
        for _ in range(MESSAGES):
            sim.publish(sim.keys.cmd_vel, BaseCommand, twist=Twist2D(linear=0.2, angular=0))
        _wait_recorded(path, sim.keys.cmd_vel, lambda: None, MESSAGES)
        process.send_signal(stop_signal)
        assert process.wait(15) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    report = summarize(path)
    assert report["complete"]
    assert {c["topic"]: c["count"] for c in report["channels"]}[sim.keys.cmd_vel] == MESSAGES
    log_text = log_path.read_text()
    assert f"to {path}" in log_text and f"wrote {report['message_count']} messages" in log_text


def test_a_recorder_killed_by_sigkill_leaves_every_flushed_chunk_replayable(
        make_node, zenoh_endpoint: str, tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    sim = make_node("sim")
    config = {"path": str(path), "flush_interval_s": 0.05}
    process = subprocess.Popen(
        [sys.executable, "-m", "services.recorder", "--connect", zenoh_endpoint, "--robot",
         "test", "--config-json", json.dumps(config)],
        cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_alive(sim, sim.keys.alive("recorder"), timeout=30)
        _wait_recorded(path, sim.keys.clock, lambda: _publish_clock(sim))
        for i in range(MESSAGES):
            sim.publish(sim.keys.cmd_vel, BaseCommand, twist=Twist2D(linear=i / 100, angular=0))
        _wait_recorded(path, sim.keys.cmd_vel, lambda: None, MESSAGES)  # flushed to disk
        process.kill()
        assert process.wait(10) == -signal.SIGKILL
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    report = summarize(path)
    assert not report["complete"]  # no summary: the process never finished the file
    counts = {c["topic"]: c["count"] for c in report["channels"]}
    assert counts[sim.keys.cmd_vel] == MESSAGES
    replayed: list[tuple[str, bytes]] = []
    assert replay(path, lambda key, data: replayed.append((key, data)), speed=0) \
        == report["message_count"]
    speeds = [BaseCommand.model_validate_json(data).twist.linear
              for key, data in replayed if key == sim.keys.cmd_vel]
    assert speeds == [i / 100 for i in range(MESSAGES)]  # all of them, in order, intact


def _publish_clock(node: Node) -> None:
    node.publish(node.keys.clock, Clock, sim_time=0.0, real_time_factor=1.0)


def _transform() -> FrameTransform:
    return FrameTransform(timestamp=Time.now(), parent_frame_id="map", child_frame_id="odom",
                          translation=Vector3(x=0, y=0, z=0), rotation=Quaternion())


def _wait_alive(node: Node, token: str, timeout: float = 10.0) -> None:
    alive = threading.Event()
    watch = node.transport.watch_liveliness(token, lambda _, up: up and alive.set())
    try:
        assert alive.wait(timeout), f"{token} never appeared"
    finally:
        watch.close()


def _wait_recorded(path: Path, key: str, publish: Callable[[], None], count: int = 1,
                   timeout: float = 10.0) -> None:
    """Until the file (flushed as it is written) holds `count` messages on `key`."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        publish()
        try:
            recorded = {c["topic"]: c["count"] for c in summarize(path)["channels"]}
        except RecordingError:  # not created yet
            recorded = {}
        if recorded.get(key, 0) >= count:
            return
        time.sleep(0.05)
    raise AssertionError(f"{path}: fewer than {count} messages on {key} after {timeout} s")
