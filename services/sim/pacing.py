"""The sim loop's pace: simulated time at a fixed multiple of wall time, without drift, what is
due at each sim time, and how fast the loop went.

Every step has a wall-clock deadline computed from the start (not from the previous step), so
sleeping late once does not shift every later step. A loop that falls far behind (a long render)
restarts the reference instead of racing to catch up.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass


class Pacer:
    def __init__(self, real_time_factor: float, max_lag_s: float = 0.5,
                 clock: Callable[[], float] = time.monotonic, sim_start: float = 0.0) -> None:
        """`sim_start`: the sim time the loop starts at (a restored simulator's is not 0)."""
        self.factor = real_time_factor
        self.max_lag_s = max_lag_s
        self._clock = clock
        self._wall0 = clock()
        self._sim0 = sim_start
        self.resyncs = 0

    def delay(self, sim_time: float) -> float:
        """Wall seconds to wait before simulating past `sim_time` (0 when as fast as possible)."""
        if self.factor <= 0:
            return 0.0
        now = self._clock()
        due = self._wall0 + (sim_time - self._sim0) / self.factor
        if now - due > self.max_lag_s:
            self._wall0, self._sim0 = now, sim_time
            self.resyncs += 1
            return 0.0
        return max(0.0, due - now)

    def achieved_factor(self, sim_time: float) -> float:
        """Sim seconds per wall second since the reference was last set."""
        wall = self._clock() - self._wall0
        return (sim_time - self._sim0) / wall if wall > 0 else 0.0


class Every:
    """A sim-time schedule: due at first, first + period, ... (late ticks are not made up)."""

    def __init__(self, period: float, first: float = 0.0) -> None:
        self.period = period
        self._next = first

    def due(self, sim_time: float) -> bool:
        if sim_time + 1e-9 < self._next:
            return False
        self._next += self.period
        if self._next <= sim_time:
            self._next = sim_time + self.period
        return True


@dataclass
class LoopStats:
    steps: int = 0
    step_seconds: float = 0.0
    renders: int = 0
    render_seconds: float = 0.0
    captures_reused: int = 0  # answered with the last frame (nothing had moved)
    captures_limited: int = 0  # refused: too soon after the last render
    achieved_factor: float = 0.0

    @property
    def mean_step_ms(self) -> float:
        return 1000 * self.step_seconds / self.steps if self.steps else 0.0

    @property
    def mean_render_ms(self) -> float:
        return 1000 * self.render_seconds / self.renders if self.renders else 0.0
