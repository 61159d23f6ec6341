"""How a goal knows that its simulator restarted under it (its robot is then not where the plan
began): a new simulator announced itself, or the simulator's clock went back."""

from __future__ import annotations

import threading

from schemas.navigation import SIM_RESTARTED

CLOCK_SLACK_S = 1e-6  # a sim time this much earlier is the same step, not a clock gone back


class SimStarts:
    """How often a simulator's liveliness token appeared; counted on a Zenoh thread, read by the
    goal's."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._count = 0

    def on_liveliness(self, _key: str, alive: bool) -> None:
        if alive:
            with self._lock:
                self._count += 1

    @property
    def count(self) -> int:
        with self._lock:
            return self._count


def restart_reason(previous_time: float, sim_time: float, new_token: bool) -> str | None:
    """Why the simulator a goal runs on is not the one it began on; None while it is."""
    if new_token:
        return f"{SIM_RESTARTED}: a new simulator announced itself during the goal"
    if sim_time < previous_time - CLOCK_SLACK_S:
        return (f"{SIM_RESTARTED}: its clock went back from {previous_time:.2f} s to "
                f"{sim_time:.2f} s")
    return None
