"""The sim loop's pace: simulated time at a fixed multiple of wall time without drift, or
unpaced (as fast as the loop goes while something moves, at an idle factor while all is still);
what is due at each sim time; and how fast the loop went in each mode.

Every step has a wall-clock deadline computed from the reference (not from the previous step), so
sleeping late once does not shift every later step. A loop that falls far behind (a long render)
restarts the reference instead of racing to catch up, and so does a change of factor.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum


class Mode(StrEnum):
    """What the loop is simulating, for its speed figures."""

    DRIVING = "driving"  # the base moves, or a follower commands it
    ARM = "arm"  # the arm plays a motion, the base is still
    IDLE = "idle"  # nothing moves


class Pacer:
    def __init__(self, real_time_factor: float, max_lag_s: float = 0.5,
                 clock: Callable[[], float] = time.monotonic, sim_start: float = 0.0,
                 idle_factor: float = 1.0) -> None:
        """`real_time_factor` <= 0: unpaced, `idle_factor` while idle; `sim_start`: the sim time
        the loop starts at (a restored simulator's is not 0)."""
        self.factor = real_time_factor
        self.idle_factor = idle_factor
        self.max_lag_s = max_lag_s
        self._clock = clock
        self._wall0 = clock()
        self._sim0 = sim_start
        self._current = self._factor(busy=False)
        self.resyncs = 0

    def _factor(self, busy: bool) -> float:
        if self.factor > 0:
            return self.factor
        return 0.0 if busy else self.idle_factor

    def delay(self, sim_time: float, busy: bool = False) -> float:
        """Wall seconds to wait before simulating past `sim_time` (0 when as fast as possible);
        `busy`: something moves (unpaced, the loop then goes as fast as it can)."""
        factor = self._factor(busy)
        now = self._clock()
        if factor != self._current:
            self._wall0, self._sim0, self._current = now, sim_time, factor
        if factor <= 0:
            return 0.0
        due = self._wall0 + (sim_time - self._sim0) / factor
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
class ModeTimes:
    """Sim and wall seconds the loop spent in each mode."""

    sim: dict[Mode, float] = field(default_factory=lambda: dict.fromkeys(Mode, 0.0))
    wall: dict[Mode, float] = field(default_factory=lambda: dict.fromkeys(Mode, 0.0))

    def add(self, mode: Mode, sim_s: float, wall_s: float) -> None:
        self.sim[mode] += sim_s
        self.wall[mode] += wall_s

    def factor(self, mode: Mode) -> float:
        wall = self.wall[mode]
        return self.sim[mode] / wall if wall > 0 else 0.0

    def describe(self) -> str:
        return ", ".join(f"{mode.value} {self.factor(mode):.1f}x ({self.sim[mode]:.1f} sim s in "
                         f"{self.wall[mode]:.2f} s)" for mode in Mode if self.sim[mode] > 0)


@dataclass
class LoopStats:
    steps: int = 0
    step_seconds: float = 0.0
    renders: int = 0
    render_seconds: float = 0.0
    captures_reused: int = 0  # answered with the last frame (nothing had moved)
    captures_limited: int = 0  # refused: too soon after the last render
    lockstep_waits: int = 0  # steps held for a follower's command
    achieved_factor: float = 0.0
    period: ModeTimes = field(default_factory=ModeTimes)  # since the last stats line
    total: ModeTimes = field(default_factory=ModeTimes)

    @property
    def mean_step_ms(self) -> float:
        return 1000 * self.step_seconds / self.steps if self.steps else 0.0

    @property
    def mean_render_ms(self) -> float:
        return 1000 * self.render_seconds / self.renders if self.renders else 0.0

    def add(self, mode: Mode, sim_s: float, wall_s: float) -> None:
        self.period.add(mode, sim_s, wall_s)
        self.total.add(mode, sim_s, wall_s)
