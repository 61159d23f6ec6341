"""Replay of recordings (timing with a fake clock) and the recorder's queue and writer loop."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from fabric.memory import MemoryTransport
from fabric.node import Node
from schemas.geometry import Twist2D
from schemas.sim import BaseCommand
from services.recorder.recorder import Recorder
from services.recorder.replay import replay, summarize
from services.recorder.writer import RecordingWriter
from tests.waiting import wait_for

T0 = 1_700_000_000_000_000_000
KEY_A, KEY_B = "orchard/r1/navigation/cmd_vel", "orchard/r1/vision/detections"


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


def recording(path: Path, offsets_s: list[float]) -> Path:
    """Messages alternating between two keys at these log-time offsets, written out of order."""
    with RecordingWriter.create(path, chunk_size=64) as writer:  # tiny chunks: merge across them
        for i in sorted(range(len(offsets_s)), key=lambda i: -offsets_s[i]):
            key = KEY_A if i % 2 == 0 else KEY_B
            writer.write(key, f'{{"i": {i}}}'.encode(), T0 + round(offsets_s[i] * 1e9))
    return path


def test_replay_keeps_order_and_divides_gaps_by_speed(tmp_path: Path) -> None:
    path = recording(tmp_path / "run.mcap", [0.0, 1.0, 3.0, 3.0, 7.0])
    clock = FakeClock()
    sent: list[tuple[float, str, bytes]] = []
    count = replay(path, lambda key, data: sent.append((clock.now - 100.0, key, data)),
                   speed=2.0, clock=clock, sleep=clock.sleep)
    assert count == 5
    assert [t for t, _, _ in sent] == pytest.approx([0.0, 0.5, 1.5, 1.5, 3.5])
    assert [data for _, _, data in sent] == [f'{{"i": {i}}}'.encode() for i in range(5)]
    assert [key for _, key, _ in sent] == [KEY_A, KEY_B, KEY_A, KEY_B, KEY_A]
    assert len(clock.sleeps) == 3  # no sleep where two messages share a time


def test_replay_catches_up_after_a_slow_publish(tmp_path: Path) -> None:
    path = recording(tmp_path / "run.mcap", [0.0, 1.0, 2.0])
    clock = FakeClock()

    def slow_publish(key: str, data: bytes) -> None:
        clock.now += 1.5  # each publish takes longer than the gap: no sleeping at all

    assert replay(path, slow_publish, speed=1.0, clock=clock, sleep=clock.sleep) == 3
    assert clock.sleeps == []


def test_replay_at_speed_zero_never_sleeps(tmp_path: Path) -> None:
    path = recording(tmp_path / "run.mcap", [0.0, 10.0, 20.0])
    clock = FakeClock()
    assert replay(path, lambda k, d: None, speed=0, clock=clock, sleep=clock.sleep) == 3
    assert clock.sleeps == []


def test_replay_stops_when_asked(tmp_path: Path) -> None:
    path = recording(tmp_path / "run.mcap", [0.0, 1.0, 2.0, 3.0])
    stop = threading.Event()
    clock = FakeClock()

    def publish(key: str, data: bytes) -> None:
        if data == b'{"i": 1}':
            stop.set()

    assert replay(path, publish, speed=1.0, stop=stop, clock=clock, sleep=clock.sleep) == 2


def test_replay_of_a_cut_off_file_sends_what_survived(tmp_path: Path) -> None:
    path = tmp_path / "crashed.mcap"
    stream = path.open("wb")
    writer = RecordingWriter(stream)
    for i in (2, 0, 1):
        writer.write(KEY_A, f'{{"i": {i}}}'.encode(), T0 + i)
    writer.flush()
    stream.close()
    sent: list[bytes] = []
    assert replay(path, lambda k, d: sent.append(d), speed=0) == 3
    assert sent == [b'{"i": 0}', b'{"i": 1}', b'{"i": 2}']


def test_recorder_writes_what_a_node_publishes_and_flushes_while_running(
        tmp_path: Path) -> None:
    path = tmp_path / "live.mcap"
    transport = MemoryTransport()
    publisher = Node("navigation", "r1", transport)
    recorder = Recorder(RecordingWriter.create(path), flush_interval_s=0.02)
    transport.subscribe("orchard/**", recorder.offer)
    stop = threading.Event()
    loop = threading.Thread(target=recorder.run, args=(stop,))
    loop.start()
    try:
        for _ in range(20):
            publisher.publish(KEY_A, BaseCommand, twist=Twist2D(linear=0.1, angular=0))
        transport.publish(KEY_B, b"\x00 garbage")
        report = wait_for(lambda: (r := summarize(path))["message_count"] == 20 and r,
                          timeout=5.0, what="20 messages flushed to disk")
        assert not report["complete"]  # flushed chunks are on disk before the file is finished
    finally:
        stop.set()
        loop.join(5)
    recorder.drain()
    recorder.writer.close()
    report = summarize(path)
    assert report["complete"] and report["message_count"] == 20
    assert recorder.writer.counts.skipped == 1 and recorder.dropped == 0


def test_a_full_queue_drops_and_counts_instead_of_blocking(tmp_path: Path) -> None:
    recorder = Recorder(RecordingWriter.create(tmp_path / "run.mcap"), capacity=3)
    for i in range(5):
        recorder.offer(KEY_A, f'{{"i": {i}}}'.encode())
    assert recorder.dropped == 2
    assert recorder.drain() == 3
    recorder.writer.close()
    assert summarize(tmp_path / "run.mcap")["message_count"] == 3


def test_a_queue_full_of_bytes_drops_big_samples_and_recovers(tmp_path: Path) -> None:
    recorder = Recorder(RecordingWriter.create(tmp_path / "run.mcap"), capacity_bytes=100)
    frame = b'{"image": "' + b"x" * 60 + b'"}'  # 72 bytes: one fits, a second does not
    recorder.offer(KEY_A, frame)
    recorder.offer(KEY_A, frame)
    recorder.offer(KEY_A, b'{"small": 1}')
    assert recorder.dropped == 1
    assert recorder.drain() == 2
    recorder.offer(KEY_A, frame)  # the writer caught up: room again
    assert recorder.dropped == 1 and recorder.drain() == 1
    recorder.writer.close()

