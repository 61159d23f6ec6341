"""The recording's file: a name that never overwrites an earlier recording, and what it got."""

from __future__ import annotations

import logging
from pathlib import Path

from services.recorder.config import RecorderConfig, default_recording_path
from services.recorder.recorder import Recorder
from services.recorder.writer import RecordingWriter

log = logging.getLogger(__name__)

_NAME_ATTEMPTS = 100


def open_recording(config: RecorderConfig) -> tuple[RecordingWriter, Path]:
    """The configured file, or one named after the UTC start time; never an existing one. A
    recorder restarted after a crash finds its first file there and goes on in `<name>-1.mcap`."""
    wanted = Path(config.path) if config.path is not None else default_recording_path()
    for attempt in range(_NAME_ATTEMPTS):
        path = wanted.with_name(f"{wanted.stem}-{attempt}{wanted.suffix}") if attempt else wanted
        try:
            writer = _create(path, config)
        except FileExistsError:
            continue
        if attempt:
            log.warning("%s exists: recording to %s instead", wanted, path)
        return writer, path
    raise FileExistsError(f"{wanted}: {_NAME_ATTEMPTS} names already taken")


def _create(path: Path, config: RecorderConfig) -> RecordingWriter:
    return RecordingWriter.create(path, config.chunk_size, config.compression)


def log_counts(path: Path, recorder: Recorder) -> None:
    counts = recorder.writer.counts
    per_key = "".join(f"\n  {n:8d}  {key}" for key, n in sorted(counts.by_key.items()))
    log.info("wrote %d messages on %d keys to %s (skipped %d not JSON objects, dropped %d)%s",
             counts.written, len(counts.by_key), path, counts.skipped, recorder.dropped, per_key)
