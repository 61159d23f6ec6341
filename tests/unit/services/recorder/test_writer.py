"""The recorder's MCAP files: channels, schemas, times, skipped payloads and cut-off files."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from schemas.base import Header, Message, Time
from schemas.geometry import FrameTransform, Quaternion, Twist2D, Vector3
from schemas.keys import Keys
from schemas.sim import BaseCommand, CompressedImage, FrameTransforms
from services.recorder.replay import RecordingError, summarize
from services.recorder.writer import RecordingWriter

KEYS = Keys("r1")
UNKNOWN_KEY = "orchard/r1/vision/detections"
T0 = 1_700_000_000_000_000_000


def header(sequence: int, stamp_ns: int) -> Header:
    return Header(stamp=Time.from_ns(stamp_ns), source="test", sequence=sequence)


def image(sequence: int, stamp_ns: int) -> CompressedImage:
    return CompressedImage(header=header(sequence, stamp_ns), timestamp=Time.from_ns(stamp_ns),
                           frame_id="camera_color_optical_frame",
                           data=base64.b64encode(b"\xff\xd8 not really a jpeg").decode(),
                           format="jpeg")


def transforms(sequence: int, stamp_ns: int) -> FrameTransforms:
    tf = FrameTransform(timestamp=Time.from_ns(stamp_ns), parent_frame_id="map",
                        child_frame_id="odom", translation=Vector3(x=1, y=2, z=0),
                        rotation=Quaternion())
    return FrameTransforms(header=header(sequence, stamp_ns), transforms=[tf])


def command(sequence: int, stamp_ns: int) -> BaseCommand:
    return BaseCommand(header=header(sequence, stamp_ns), twist=Twist2D(linear=0.5, angular=0))


def encoded(message: Message) -> bytes:
    return message.model_dump_json().encode()


def write_samples(path: Path) -> RecordingWriter:
    """Three of each known kind (sent 5 ms before they arrive) and one unknown-key object."""
    with RecordingWriter.create(path) as writer:
        for i in range(3):
            sent, arrived = T0 + i * 100_000_000, T0 + i * 100_000_000 + 5_000_000
            writer.write(KEYS.camera_image, encoded(image(i, sent)), arrived)
            writer.write(KEYS.tf, encoded(transforms(i, sent)), arrived + 1)
            writer.write(KEYS.tf_static, encoded(transforms(i, sent)), arrived + 2)
            writer.write(KEYS.cmd_vel, encoded(command(i + 10, sent)), arrived + 3)
        writer.write(UNKNOWN_KEY, b'{"boxes": []}', T0 + 400_000_000)
    return writer


def read_all(path: Path) -> tuple[dict, list]:
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        messages = [(schema, channel, message) for schema, channel, message
                    in reader.iter_messages(log_time_order=True)]
    assert summary is not None
    return summary, messages


def test_every_key_gets_a_json_channel_and_a_json_schema(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_samples(path)
    summary, _ = read_all(path)
    channels = {c.topic: c for c in summary.channels.values()}
    schemas = {topic: summary.schemas[c.schema_id] for topic, c in channels.items()}
    assert set(channels) == {KEYS.camera_image, KEYS.tf, KEYS.tf_static, KEYS.cmd_vel,
                             UNKNOWN_KEY}
    assert {c.message_encoding for c in channels.values()} == {"json"}
    assert {s.encoding for s in schemas.values()} == {"jsonschema"}
    assert schemas[KEYS.camera_image].name == "foxglove.CompressedImage"
    assert schemas[KEYS.tf].name == "foxglove.FrameTransforms"
    assert schemas[KEYS.tf].id == schemas[KEYS.tf_static].id  # one schema per model
    assert schemas[KEYS.cmd_vel].name == "orchard.BaseCommand"
    assert schemas[UNKNOWN_KEY].name == UNKNOWN_KEY
    assert json.loads(schemas[UNKNOWN_KEY].data) == {"type": "object"}
    image_schema = json.loads(schemas[KEYS.camera_image].data)
    assert image_schema["type"] == "object"
    assert image_schema["properties"]["data"]["contentEncoding"] == "base64"
    assert {"timestamp", "frame_id", "data", "format"} <= set(image_schema["properties"])


def test_times_and_sequences_come_from_arrival_and_the_sender_header(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    writer = write_samples(path)
    assert writer.counts.by_key[KEYS.cmd_vel] == 3 and writer.counts.written == 13
    summary, messages = read_all(path)
    assert summary.statistics.message_count == 13
    commands = [m for _, c, m in messages if c.topic == KEYS.cmd_vel]
    assert [m.sequence for m in commands] == [10, 11, 12]
    for i, message in enumerate(commands):
        assert message.publish_time == T0 + i * 100_000_000
        assert message.log_time == T0 + i * 100_000_000 + 5_000_003
        assert BaseCommand.model_validate_json(message.data).header.sequence == i + 10
    unknown = next(m for _, c, m in messages if c.topic == UNKNOWN_KEY)
    assert unknown.publish_time == unknown.log_time and unknown.sequence == 0


@pytest.mark.parametrize("payload", [b"\xff\xfe", b"not json", b"[1, 2]", b"42", b'"text"', b""])
def test_a_payload_that_is_not_a_json_object_is_skipped_and_counted(
        tmp_path: Path, payload: bytes) -> None:
    path = tmp_path / "run.mcap"
    with RecordingWriter.create(path) as writer:
        assert not writer.write(KEYS.cmd_vel, payload, T0)
        assert writer.write(KEYS.cmd_vel, encoded(command(0, T0)), T0 + 1)
    assert writer.counts.skipped == 1 and writer.counts.written == 1
    assert summarize(path)["message_count"] == 1


def test_a_header_with_nonsense_fields_falls_back_to_arrival_time(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with RecordingWriter.create(path) as writer:
        writer.write(UNKNOWN_KEY, b'{"header": {"stamp": {"sec": -5, "nsec": 0}, "sequence": 1}}',
                     T0)
        writer.write(UNKNOWN_KEY, b'{"header": {"stamp": "yesterday"}}', T0 + 1)
        writer.write(UNKNOWN_KEY, b'{"header": {"stamp": {"sec": 1e30, "nsec": 0}}}', T0 + 2)
    _, messages = read_all(path)
    assert [m.publish_time for _, _, m in messages] == [T0, T0 + 1, T0 + 2]


def test_an_existing_recording_is_never_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_samples(path)
    with pytest.raises(FileExistsError, match="never overwrites"):
        RecordingWriter.create(path)
    assert summarize(path)["message_count"] == 13


def test_summary_of_a_finished_file(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_samples(path)
    report = summarize(path)
    assert report["complete"] and report["message_count"] == 13
    assert report["path"] == str(path)
    by_topic = {c["topic"]: c for c in report["channels"]}
    assert by_topic[KEYS.tf] == {
        "topic": KEYS.tf, "schema": "foxglove.FrameTransforms", "schema_encoding": "jsonschema",
        "message_encoding": "json", "count": 3, "first_log_time_ns": T0 + 5_000_001,
        "last_log_time_ns": T0 + 205_000_001}
    assert report["start_ns"] == T0 + 5_000_000 and report["end_ns"] == T0 + 400_000_000
    assert report["duration_s"] == pytest.approx(0.395)


def test_a_file_cut_off_after_its_chunks_summarises_as_incomplete(tmp_path: Path) -> None:
    """What a killed recorder leaves: flushed chunks, no summary."""
    path = tmp_path / "crashed.mcap"
    stream = path.open("wb")
    writer = RecordingWriter(stream)
    for i in range(5):
        writer.write(KEYS.cmd_vel, encoded(command(i, T0 + i)), T0 + i)
    writer.flush()
    writer.write(KEYS.tf, encoded(transforms(0, T0 + 9)), T0 + 9)
    writer.flush()
    stream.close()  # no finish(): the process died
    report = summarize(path)
    assert not report["complete"] and report["message_count"] == 6
    assert {c["topic"]: c["count"] for c in report["channels"]} == {KEYS.cmd_vel: 5, KEYS.tf: 1}


@pytest.mark.parametrize("cut", [1, 40, 400])
def test_a_finished_file_with_bytes_cut_off_the_end_still_summarises(
        tmp_path: Path, cut: int) -> None:
    path = tmp_path / "run.mcap"
    write_samples(path)
    data = path.read_bytes()
    path.write_bytes(data[:-cut])
    report = summarize(path)
    assert not report["complete"]
    assert 0 < report["message_count"] <= 13


def test_a_file_cut_inside_a_chunk_keeps_the_chunks_before_it(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with RecordingWriter.create(path) as writer:
        for i in range(4):
            writer.write(KEYS.cmd_vel, encoded(command(i, T0 + i)), T0 + i)
        writer.flush()
        first_chunk_end = path.stat().st_size
        for i in range(4, 8):
            writer.write(KEYS.cmd_vel, encoded(command(i, T0 + i)), T0 + i)
        writer.flush()
        second_chunk_end = path.stat().st_size
    path.write_bytes(path.read_bytes()[:(first_chunk_end + second_chunk_end) // 2])
    report = summarize(path)
    assert not report["complete"] and report["message_count"] == 4


def test_a_file_with_nothing_after_the_magic_is_an_empty_incomplete_recording(
        tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")
    report = summarize(path)
    assert not report["complete"] and report["message_count"] == 0


def test_an_empty_recording_summarises(tmp_path: Path) -> None:
    path = tmp_path / "empty.mcap"
    RecordingWriter.create(path).close()
    report = summarize(path)
    assert report["complete"] and report["message_count"] == 0 and report["channels"] == []
    assert report["duration_s"] == 0.0 and report["start_ns"] is None


@pytest.mark.parametrize("content", [None, b"", b"garbage, not an mcap file at all"])
def test_a_missing_or_garbage_file_raises_a_clear_error(tmp_path: Path,
                                                        content: bytes | None) -> None:
    path = tmp_path / "bad.mcap"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(RecordingError, match=r"bad\.mcap: (cannot read|not an MCAP file)"):
        summarize(path)
