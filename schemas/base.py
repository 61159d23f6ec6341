"""The common base of every message: strict models and a header."""

from __future__ import annotations

import time
from typing import Self

from pydantic import BaseModel, ConfigDict, Field

from schemas.failure import FailureCode


class Strict(BaseModel):
    """Rejects unknown fields so a typo in a message is an error, not a silent default."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Time(Strict):
    """A point in time as Foxglove and ROS write it."""

    sec: int = Field(ge=0)
    nsec: int = Field(ge=0, lt=1_000_000_000)

    @classmethod
    def from_ns(cls, ns: int) -> Self:
        return cls(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    @classmethod
    def from_seconds(cls, seconds: float) -> Self:
        return cls.from_ns(round(seconds * 1e9))

    @classmethod
    def now(cls) -> Self:
        return cls.from_ns(time.time_ns())

    def to_ns(self) -> int:
        return self.sec * 1_000_000_000 + self.nsec


class Header(Strict):
    """Who sent a message, when (wall clock, UTC), and its place in the sender's sequence."""

    stamp: Time
    source: str = Field(min_length=1)
    sequence: int = Field(ge=0)


class Message(Strict):
    """Every message on the fabric carries a header."""

    header: Header


class ErrorReply(Strict):
    """The body of a Zenoh error reply: what was wrong with the request."""

    error: str
    key: str
    code: FailureCode | None = Field(default=None, description="What was wrong, for programs "
                                     "(error says it for people)")
