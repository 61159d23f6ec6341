"""The pick-IK station search: the poses it tries stand where their geometry says (the arm base
the asked distance short of the fruit, facing it), nearest first, and a planned station that
serves the fruit is taken before any new one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.harvest.placement.ik_search import IkSearch, facing_poses, search_station

FRUIT = np.array([2.0, 0.3, 1.6])
ARM = np.array([0.39, 0.0])  # link0 in base_link


def _link0(base) -> np.ndarray:
    x, y, yaw = base
    return np.array([x + math.cos(yaw) * ARM[0] - math.sin(yaw) * ARM[1],
                     y + math.sin(yaw) * ARM[0] + math.cos(yaw) * ARM[1]])


def test_each_pose_puts_the_arm_base_the_distance_short_of_the_fruit() -> None:
    search = IkSearch(distances_m=(0.35, 0.5), along_m=(0.0, 0.2), turns_rad=(0.0, 0.3))
    poses = list(facing_poses(FRUIT, [math.pi / 2], ARM, search))
    assert len(poses) == 8
    for (d, a, turn), base in zip([(d, a, t) for d in (0.35, 0.5) for a in (0.0, 0.2)
                                   for t in (0.0, 0.3)], poses, strict=True):
        link0 = _link0(base)
        # facing +y: the arm base is d below the fruit in y, slid a along -x
        assert link0 == pytest.approx([FRUIT[0] - a, FRUIT[1] - d])
        assert base[2] == pytest.approx(math.pi / 2 + turn)


def test_a_planned_station_that_serves_the_fruit_comes_first() -> None:
    planned = (1.0, -1.0, math.pi / 2)
    tried = []

    def grasp(base, fruit) -> bool:
        tried.append(base)
        return True

    assert search_station(FRUIT, [math.pi / 2], ARM, lambda *b: True, grasp, IkSearch(),
                          [planned]) == planned
    assert tried == [planned]


def test_no_pose_is_tried_where_the_footprint_is_blocked_and_none_is_found_without_a_grasp(
        ) -> None:
    tried = []
    found = search_station(FRUIT, [math.pi / 2, -math.pi / 2], ARM, lambda x, y, yaw: y < 0,
                           lambda base, fruit: tried.append(base) or False, IkSearch())
    assert found is None
    assert tried and all(b[1] < 0 for b in tried)
    assert len(tried) == 27  # the lane side only: 3 distances x 3 slides x 3 turns
