"""The recorder's configuration, and where a recording goes when no file is named."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

from pydantic import Field

from schemas.base import Strict
from schemas.keys import ALL

RECORDINGS_DIR = Path("recordings")


def default_recording_path(now: datetime | None = None) -> Path:
    """recordings/<UTC start time>.mcap, relative to the working directory."""
    return RECORDINGS_DIR / (now or datetime.now(UTC)).strftime("%Y-%m-%dT%H-%M-%SZ.mcap")


class RecorderConfig(Strict):
    path: str | None = Field(
        default=None,
        description="The MCAP file to write; None: recordings/<UTC start time>.mcap")
    key: str = Field(default=ALL, min_length=1,
                     description="Key expression to record; the default takes every robot")
    flush_interval_s: float = Field(
        default=1.0, gt=0, description="How often the open chunk is closed: what a crash loses")
    chunk_size: int = Field(default=1024 * 1024, gt=0, description="Bytes before a chunk closes")
    compression: Literal["zstd", "none"] = "zstd"
    queue_capacity: int = Field(
        default=10_000, gt=0,
        description="Samples waiting for the writer; beyond it new ones are dropped and counted")
    queue_capacity_bytes: int = Field(
        default=256 * 1024 * 1024, gt=0,
        description="Bytes waiting for the writer; beyond it new samples are dropped and counted")
