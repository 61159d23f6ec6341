"""What a reachability map is built from, and the test a stored pose passed to be in it.

The builder, the indices and the map file all read this; it imports none of them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from services.harvest.reach.workspace import DEFAULT_ORIENTATIONS, DEFAULT_RESOLUTION

Progress = Callable[[str, float], None]  # (stage, fraction of the build done)

ACCEPT_POSITION_TOL_M = 1e-3
ACCEPT_ANGLE_TOL_RAD = np.deg2rad(0.5)


@dataclass(frozen=True)
class MapConfig:
    """What a map is built from; all of it goes into the map's meta."""

    resolution: float = DEFAULT_RESOLUTION
    orientations: int = DEFAULT_ORIENTATIONS
    roll: str = "free"  # "free": any roll about the approach axis; "fixed": the reference roll
    weights: tuple[float, float, float] = (5.0, 3.0, 2.0)  # HI : RI : MI (Table 2, section 5.4)
    seed: int = 0
    seed_samples: int = 300_000
    harvest_cone_deg: float = 60.0
    pregrasp_m: float = 0.05

    def __post_init__(self) -> None:
        if not self.resolution > 0:
            raise ValueError(f"resolution must be > 0, got {self.resolution}")
        if self.orientations < 1:
            raise ValueError(f"orientations must be >= 1, got {self.orientations}")
        if self.roll not in ("free", "fixed"):
            raise ValueError(f"roll must be 'free' or 'fixed', got {self.roll!r}")
        if len(self.weights) != 3 or min(self.weights) < 0 or sum(self.weights) <= 0:
            raise ValueError(f"weights must be three non-negative numbers, got {self.weights}")
