"""Stations the map cannot propose, found by the pick's own IK.

The map's harvest poses are level, so none reaches a fruit hung higher than the arm's level
reach (1.573 m here); the pick tilts its approach up to 40 deg and reaches some of those. Around
such a fruit (or one every candidate of which failed), on each side of the row asked, base poses
facing it with the arm base 0.35-0.65 m short of it, slid along the row and turned a little, are
tried nearest first: the first whose footprint is clear and for which the pick's IK finds a
collision-free grasp among the trees is the station. A station already planned that serves the
fruit is preferred to a new one.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np

Base = tuple[float, float, float]  # base_link x, y, yaw in `map`


@dataclass(frozen=True)
class IkSearch:
    distances_m: tuple[float, ...] = (0.35, 0.5, 0.65)  # arm base to fruit, horizontally
    along_m: tuple[float, ...] = (0.0, -0.2, 0.2)  # each pose tried costs a scene: 20-60 ms
    turns_rad: tuple[float, ...] = (0.0, -0.3, 0.3)


def facing_poses(fruit: np.ndarray, sides: Iterable[float], arm_offset: np.ndarray,
                 search: IkSearch) -> Iterator[Base]:
    """Base poses facing `fruit` (map) from each side (a yaw facing the row), nearest first;
    `arm_offset`: link0 in base_link (x, y)."""
    for side, d, a, turn in itertools.product(sides, search.distances_m, search.along_m,
                                              search.turns_rad):
        facing = np.array([math.cos(side), math.sin(side)])
        link0 = fruit[:2] - d * facing + a * np.array([-facing[1], facing[0]])
        yaw = side + turn
        c, s = math.cos(yaw), math.sin(yaw)
        yield (float(link0[0] - (c * arm_offset[0] - s * arm_offset[1])),
               float(link0[1] - (s * arm_offset[0] + c * arm_offset[1])), float(yaw))


def search_station(fruit: np.ndarray, sides: Iterable[float], arm_offset: np.ndarray,
                   clear: Callable[[float, float, float], bool],
                   grasp: Callable[[Base, np.ndarray], bool], search: IkSearch,
                   planned: Iterable[Base] = ()) -> Base | None:
    """A base pose from which `grasp` holds for `fruit`, or None: a planned one first."""
    for base in itertools.chain(planned, (b for b in facing_poses(fruit, sides, arm_offset,
                                                                  search) if clear(*b))):
        if grasp(base, fruit):
            return base
    return None
