"""The newest base states from the simulator, stored on a Zenoh thread and waited for by a goal's
thread, so a goal's command rate follows the simulator's."""

from __future__ import annotations

import threading
import time
from collections import deque

from schemas.sim import BaseState

_WAIT_SLICE_S = 0.05  # how often a goal waiting for base states looks at its cancel flag


class BaseStates:
    """The newest base states from the simulator, and a way to wait for the next one."""

    def __init__(self, keep: int = 50) -> None:
        self._changed = threading.Condition()
        self._recent: deque[BaseState] = deque(maxlen=keep)
        self._count = 0

    def put(self, state: BaseState) -> None:
        with self._changed:
            self._recent.append(state)
            self._count += 1
            self._changed.notify_all()

    def latest(self) -> tuple[int, BaseState | None]:
        with self._changed:
            return self._count, self._recent[-1] if self._recent else None

    def wait_after(self, count: int, timeout: float,
                   cancel: threading.Event) -> tuple[int, BaseState] | None:
        """The first state newer than the `count`th; None on timeout or once `cancel` is set."""
        deadline = time.monotonic() + timeout
        with self._changed:
            while self._count <= count:
                left = deadline - time.monotonic()
                if left <= 0 or cancel.is_set():
                    return None
                self._changed.wait(min(left, _WAIT_SLICE_S))
            return self._count, self._recent[-1]

    def nearest(self, sim_time: float) -> BaseState | None:
        with self._changed:
            return min(self._recent, key=lambda s: abs(s.sim_time - sim_time), default=None)
