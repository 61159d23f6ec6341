"""The restart policy: what to do when a service's process exits, and when it may restart."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from deploy.fleet import ServiceSpec

MAX_BACKOFF_S = 10.0


@dataclass(frozen=True)
class Verdict:
    state: Literal["restarting", "stopped", "failed"]
    delay_s: float = 0.0


def judge_exit(spec: ServiceSpec, exit_code: int, recent_restarts: int) -> Verdict:
    """What to do when a service's process exits, given its restarts within the restart window."""
    failed = exit_code != 0
    wanted = spec.restart == "always" or (spec.restart == "on-failure" and failed)
    if not wanted:
        return Verdict("failed" if failed else "stopped")
    if recent_restarts >= spec.max_restarts:
        return Verdict("failed")
    return Verdict("restarting", min(spec.backoff_s * 2**recent_restarts, MAX_BACKOFF_S))


class RestartHistory:
    """One service's restarts: those within the sliding restart window count towards its limit,
    and the next may start once its backoff has passed. The clock is injectable (tests)."""

    def __init__(self, spec: ServiceSpec, clock: Callable[[], float] = time.monotonic) -> None:
        self._spec, self._clock = spec, clock
        self._times: deque[float] = deque()
        self.restart_at = 0.0

    def on_exit(self, exit_code: int) -> Verdict:
        now = self._clock()
        window_start = now - self._spec.restart_window_s
        while self._times and self._times[0] < window_start:
            self._times.popleft()
        verdict = judge_exit(self._spec, exit_code, len(self._times))
        if verdict.state == "restarting":
            self._times.append(now)
            self.restart_at = now + verdict.delay_s
        return verdict

    def due(self) -> bool:
        """Whether the backoff of the last restarting verdict has passed."""
        return self._clock() >= self.restart_at
