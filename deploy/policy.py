"""The restart policy: what to do when a service's process exits."""

from __future__ import annotations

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
