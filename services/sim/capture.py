"""What camera captures may cost the sim loop: a render holds the loop (PyBullet is not
thread-safe), so a peer asking for frames back to back would stall the simulation (5x real time
fell to 1.5x under one flooding client).

Captures are served one at a time (a queue of one) and a render must pass two limits:

- the camera's frame rate, in SIMULATED time: renders are at least `frame_interval_s` of sim time
  apart (1/30 s: a D435i streams 30 frames a second of *its* time). Counted in sim time, the
  limit costs the fleet's own perception nothing whatever the simulator's pace: unpaced, the next
  frame is due as soon as the simulation has moved on, not after some wall time.
- a flood limit, in WALL time, on the share of the loop's time renders may take: after a render
  that held the loop for d wall seconds the next may start no sooner than d * (1 - s) / s wall
  seconds after it ended, s = `max_render_share` (1: no flood limit). Renders then hold the loop
  for at most d / (d + d * (1 - s) / s) = s of the wall time, whoever asks and however often.
  Why s = 0.8, a gap of d / 4 (~25-35 ms after a 0.09-0.13 s render): a legitimate client
  (perception: decode the images, detect ~30 ms, fuse, then the harvest moves the arm) always
  spends more than that between two captures, so it never meets the limit, while a client asking
  back to back leaves the loop at least 20 % of the wall time to step the world.
  Queries carry no verified identity (any peer may send one, under any name), so the limit is on
  the loop's share, for all askers together, not per client: a per-client limit would be undone
  by a flood sent under many names.

A capture asked for before both limits allow one gets the last frame again when nothing it shows
has moved since (its `sim_time` says when it was taken), and otherwise a "rate limited" error
saying how long to wait: in simulated time for the frame rate, in wall time for the flood limit.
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
    def __init__(self, frame_interval_s: float, max_render_share: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """`frame_interval_s`: sim seconds between renders (0: no frame-rate limit);
        `max_render_share`: the share of the wall time renders may hold the loop, in (0, 1]
        (1: no flood limit); `clock`: wall time."""
        if frame_interval_s < 0:
            raise ValueError(f"frame_interval_s must be >= 0, not {frame_interval_s}")
        if not 0 < max_render_share <= 1:
            raise ValueError(f"max_render_share must be in (0, 1], not {max_render_share}")
        self.frame_interval_s = frame_interval_s
        self.max_render_share = max_render_share
        self._clock = clock
        self._last: Frame | None = None
        self._next_wall: float | None = None  # when the flood limit lets the next render start

    def admit(self, scene_version: int, sim_time: float) -> Frame | None:
        """Before a capture at `sim_time` (the simulator's clock now): the last frame when it may
        be answered again, None when a render may go ahead; raises RateLimited when neither."""
        last = self._last
        if last is None:
            return None
        sim_wait = last.sim_time + self.frame_interval_s - sim_time
        wall_wait = self._next_wall - self._clock() if self._next_wall is not None else 0.0
        if sim_wait <= 0 and wall_wait <= 0:
            return None
        if last.scene_version == scene_version:
            return last
        if sim_wait > 0:
            raise RateLimited(
                f"rate limited: the camera renders at most once per {self.frame_interval_s:.3f} s "
                f"of simulated time and the scene has changed since the last frame; ask again "
                f"in {sim_wait:.3f} s of simulated time")
        raise RateLimited(
            f"rate limited: renders may hold the sim loop for at most "
            f"{100 * self.max_render_share:.0f} % of the wall time and the scene has changed "
            f"since the last frame; ask again in {wall_wait:.3f} s")

    def rendered(self, frame: Frame, took_s: float) -> None:
        """After a render that held the loop for `took_s` wall seconds and ended now."""
        s = self.max_render_share
        self._last = frame
        self._next_wall = self._clock() + took_s * (1 - s) / s
