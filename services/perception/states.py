"""The robot's recent joint and base states by simulated time, to place an image where the
camera was when it was taken (a TF buffer of two streams)."""

from __future__ import annotations

import threading
from collections import deque
from typing import Generic, Protocol, TypeVar


class Stamped(Protocol):
    @property
    def sim_time(self) -> float: ...


S = TypeVar("S", bound=Stamped)


class StateBuffer(Generic[S]):
    """The last `size` states; written on a Zenoh thread, read on the query's."""

    def __init__(self, size: int = 100) -> None:
        self._states: deque[S] = deque(maxlen=size)
        self._lock = threading.Lock()

    def put(self, state: S) -> None:
        with self._lock:
            if self._states and state.sim_time < self._states[-1].sim_time:
                self._states.clear()  # the simulator restarted: its clock began again
            self._states.append(state)

    def at(self, sim_time: float, skew_s: float) -> S | None:
        """The state nearest `sim_time`, if one is within `skew_s` of it."""
        with self._lock:
            states = list(self._states)
        if not states:
            return None
        nearest = min(states, key=lambda s: abs(s.sim_time - sim_time))
        return nearest if abs(nearest.sim_time - sim_time) <= skew_s else None
