"""What camera captures may cost the sim loop: a render holds the loop (PyBullet is not
thread-safe), so a peer asking for frames back to back would stall the simulation (5x real time
fell to 1.5x under one flooding client).

Captures are served one at a time (a queue of one) and renders are at least `min_interval_s` of
wall time apart, counted from the end of one to the start of the next, so renders hold the loop
for at most render / (render + interval) of the time whoever asks. A capture asked for sooner gets
the last frame again when nothing it shows has moved since (its `sim_time` says when it was taken),
and otherwise a "rate limited" error saying when to ask again.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

from schemas.failure import FailureCode
from services.sim.camera import Capture
from services.sim.frames import Transform


class RateLimited(Exception):
    code = FailureCode.RATE_LIMITED  # what the capture's error reply says, for the asker to retry


@dataclass
class Frame:
    """A rendered capture, kept to answer with again: what was seen and when."""

    capture: Capture
    pose: Transform
    sim_time: float
    scene_version: int
    color_jpeg: str
    depth_png: str | None


class CaptureLimiter:
    def __init__(self, min_interval_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.min_interval_s = min_interval_s
        self._clock = clock
        self._last: Frame | None = None
        self._ended: float | None = None

    def admit(self, scene_version: int) -> Frame | None:
        """Before a capture: the last frame when it may be answered again, None when a render
        may go ahead; raises RateLimited when neither."""
        if self._ended is None:
            return None
        wait = self._ended + self.min_interval_s - self._clock()
        if wait <= 0:
            return None
        last = self._last
        if last is not None and last.scene_version == scene_version:
            return last
        raise RateLimited(f"rate limited: the camera renders at most once per "
                          f"{self.min_interval_s:.2f} s of wall time and the scene has changed "
                          f"since the last frame; ask again in {wait:.2f} s")

    def rendered(self, frame: Frame) -> None:
        """After a render: it ended now."""
        self._last, self._ended = frame, self._clock()
