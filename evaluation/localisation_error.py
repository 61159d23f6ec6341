"""How far the localiser's estimate was from the truth over a mission: the estimate
(keys.base_state) and the simulator's true pose on its evaluation channel (keys.base_truth),
paired by sim time (both are stamped with the simulator step they describe), read by the judge
alone."""

from __future__ import annotations

import math
import threading

import numpy as np

from fabric.node import Node
from schemas.geometry import Pose2D, wrap_angle
from schemas.sim import BaseState

UNPAIRED_KEEP_S = 5.0  # sim seconds a pose waits for its other half (the other is late or thinned)


class LocalisationErrors:
    """Thread-safe: the two subscriptions add, the judge reads."""

    def __init__(self) -> None:
        self._waiting: dict[str, dict[float, Pose2D]] = {"estimate": {}, "truth": {}}
        self._errors: list[tuple[float, float, float]] = []  # sim time, metres, radians
        self._lock = threading.Lock()

    def add(self, kind: str, message: BaseState) -> None:
        other = "truth" if kind == "estimate" else "estimate"
        with self._lock:
            match = self._waiting[other].pop(message.sim_time, None)
            if match is None:
                mine = self._waiting[kind]
                mine[message.sim_time] = message.pose
                for t in [t for t in mine if t < message.sim_time - UNPAIRED_KEEP_S]:
                    del mine[t]
                return
            estimate, truth = ((message.pose, match) if kind == "estimate"
                               else (match, message.pose))
            self._errors.append((message.sim_time,
                                 math.hypot(estimate.x - truth.x, estimate.y - truth.y),
                                 abs(wrap_angle(estimate.yaw - truth.yaw))))

    def restart(self) -> None:
        """Count from now (a mission's start)."""
        with self._lock:
            self._errors.clear()

    def figures(self) -> dict | None:
        """RMS and max of the position (m) and yaw (degrees) errors, and the first pair's; None
        where no pair was heard."""
        with self._lock:
            errors = np.array(self._errors)
        if not len(errors):
            return None
        position, yaw = errors[:, 1], np.degrees(errors[:, 2])
        return {"samples": len(errors),
                "position_rms_m": round(float(np.sqrt(np.mean(position ** 2))), 4),
                "position_max_m": round(float(position.max()), 4),
                "yaw_rms_deg": round(float(np.sqrt(np.mean(yaw ** 2))), 3),
                "yaw_max_deg": round(float(yaw.max()), 3),
                "first_position_m": round(float(position[0]), 4),
                "first_yaw_deg": round(float(yaw[0]), 3)}


def watch_localisation(node: Node) -> LocalisationErrors:
    errors = LocalisationErrors()
    node.subscribe(node.keys.base_state, BaseState, lambda m: errors.add("estimate", m))
    node.subscribe(node.keys.base_truth, BaseState, lambda m: errors.add("truth", m))
    return errors
