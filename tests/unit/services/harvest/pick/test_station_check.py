"""The pick's grasp test at candidate stations: fruits given in map, each base with its own
trees, checked against a reach placed here through Pinocchio's own frames."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

import description
from schemas.geometry import Pose2D
from schemas.world import Canopy, Tree, Trunk
from services.harvest.pick.station_check import station_grasp_check

IN_REACH_LINK0 = np.array([0.55, -0.15, 0.75])  # a fruit the stowed arm grasps (test_sequence)
BASE = (10.0, 5.0, math.pi / 2)  # away from the origin and turned: map is not base_link
ELSEWHERE = (-4.0, 2.0, 0.0)


def _in_map(link0_point: np.ndarray, base: tuple[float, float, float]) -> np.ndarray:
    """Where a point in link0 of the arm on a base at `base` is in map, by the URDF's frames."""
    model = pin.buildModelFromUrdf(str(description.URDF_PATH))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    map_base = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, base[2]),
                       np.array([base[0], base[1], description.BASE_LINK_HEIGHT]))
    return map_base * data.oMf[model.getFrameId(description.ARM_BASE_FRAME)] * link0_point


def _trunk_at(x: float, y: float) -> Tree:
    return Tree(id="t", trunk=Trunk(position=(x, y), radius=0.1, height=2.0),
                canopy=Canopy(center=(x, y, 1.6), radii=(0.8, 0.8, 0.6)),
                nominal_stop=Pose2D(x=x, y=y - 1.2, yaw=math.pi / 2))


def test_a_fruit_in_reach_passes_and_one_beyond_it_fails() -> None:
    check = station_grasp_check([], [])
    assert check(BASE, _in_map(IN_REACH_LINK0, BASE))
    assert not check(BASE, _in_map(np.array([2.0, 0.0, 0.75]), BASE))


def test_a_trunk_in_the_arms_way_fails_the_grasp_at_its_station_only() -> None:
    link0 = _in_map(np.zeros(3), BASE)
    fruit = _in_map(IN_REACH_LINK0, BASE)
    between = (link0 + fruit) / 2
    check = station_grasp_check([_trunk_at(between[0], between[1])], [])
    assert not check(BASE, fruit)
    # the same fruit relative to a base far from that trunk: a scene of its own, without it
    assert check(ELSEWHERE, _in_map(IN_REACH_LINK0, ELSEWHERE))
