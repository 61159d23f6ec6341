"""A closed-loop follower in step with the simulator, at any pace.

A follower (navigation) answers each base state with a command. Paced at a few times real
time, that answer lands a step or two later; unpaced, the loop would run on for many steps before
it came, and the follower's tracking would get worse the faster the machine. So a command that
says which state it answers (`BaseCommand.state_time`) is applied exactly `latency_s` of sim time
after that state, and the loop does not simulate past that moment until the answer has come, or
until `timeout_s` of wall time passed (a follower that stopped answering: the loop goes on, and
the base's watchdog stops it as on a robot). The drive is then the same whatever the pace.

Only the loop's thread uses this.
"""

from __future__ import annotations

import bisect
import time
from collections.abc import Callable

Apply = Callable[[], None]
_EPS = 1e-9


class Lockstep:
    def __init__(self, latency_s: float, timeout_s: float, quiet_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """`quiet_s`: sim seconds without a follower's command after which none is driving (the
        base's watchdog timeout)."""
        self.latency_s, self.timeout_s, self.quiet_s = latency_s, timeout_s, quiet_s
        self._clock = clock
        self._queued: list[tuple[float, Apply]] = []  # (when it applies, the command)
        self._awaited: float | None = None  # the state whose answer the loop waits for
        self._since = 0.0
        self.engaged = False  # the last command came from a follower
        self._heard = 0.0  # the sim time a follower's command came last
        self.timeouts = 0

    def state_published(self, sim_time: float) -> None:
        """A base state went out: while a follower drives, its answer is awaited."""
        if self.engaged:
            self._awaited, self._since = sim_time, self._clock()

    def command(self, state_time: float | None, apply: Apply, sim_time: float) -> None:
        """A command came: a follower's waits for its moment, any other applies now and ends
        the follower's turn (a stop, a person's joystick)."""
        if state_time is None:
            self._queued.clear()
            self._awaited, self.engaged = None, False
            apply()
            return
        self.engaged, self._heard = True, sim_time
        # an answer to a state not yet sent (a foreign or broken follower) counts from now
        at = min(state_time, sim_time) + self.latency_s
        if at <= sim_time + _EPS:  # late (the loop went on without it): at once
            apply()
        else:
            bisect.insort(self._queued, (at, apply), key=lambda queued: queued[0])
        if self._awaited is not None and state_time >= self._awaited - _EPS:
            self._awaited = None

    def apply_due(self, sim_time: float) -> None:
        """Before stepping from `sim_time`: the follower's commands whose moment it is."""
        while self._queued and self._queued[0][0] <= sim_time + _EPS:
            self._queued.pop(0)[1]()

    def holds(self, sim_time: float) -> bool:
        """Whether the loop must wait before stepping from `sim_time`: an answer is awaited
        and its moment has come; False (and counted) once the wait timed out."""
        if self._awaited is None or sim_time + _EPS < self._awaited + self.latency_s:
            return False
        if self._clock() - self._since < self.timeout_s:
            return True
        self._awaited = None
        self.timeouts += 1
        return False

    def driving(self, sim_time: float) -> bool:
        """Whether a follower drives the base: its last command came within `quiet_s`. One that
        went quiet (stopped, crashed) is no longer waited for; the watchdog stops the base."""
        if self.engaged and sim_time - self._heard > self.quiet_s:
            self._queued.clear()
            self._awaited, self.engaged = None, False
        return self.engaged
