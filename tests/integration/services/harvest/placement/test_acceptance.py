"""Issue 4's acceptance, the part PyBullet checks: every planned grasp by PyBullet's forward
kinematics and contact queries on the URDF (not the planner's numpy kinematics or
Pinocchio collision model), each station's footprint by plain geometry against the world
(the rest: tests/unit/services/harvest/placement/test_acceptance.py)."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

from description import (
    ARM_BASE_FRAME,
    BASE_LINK_HEIGHT,
    TOOL_FRAME,
    URDF_PATH,
)
from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_WIDTH
from schemas.sim import ARM_JOINTS
from services.harvest.placement.planner import PlanningMaps
from tests.placement_plans import METHODS, SEEDS, plan_worlds

pytestmark = pytest.mark.integration

TCP_TOLERANCE_M = 0.015
APPROACH_CONE_DEG = 60.0  # the map's harvest cone, which the planner's approach cone defaults to
ARM_LINKS = ("link1", "link2", "link3", "link4", "link5", "link6", "camera_link")
CHAIN = {"link1": 1, "link2": 2, "link3": 3, "link4": 4, "link5": 5, "link6": 6,
         "camera_link": 6}


@pytest.fixture(scope="module")
def maps() -> PlanningMaps:
    return PlanningMaps.load()


@pytest.fixture(scope="module")
def plans(maps):
    return plan_worlds(maps)


class Bullet:
    """The URDF in a DIRECT PyBullet client, base_link placed by hand."""

    def __init__(self) -> None:
        self.client = pb.connect(pb.DIRECT)
        self.robot = pb.loadURDF(str(URDF_PATH), useFixedBase=True, physicsClientId=self.client)
        self.links = {pb.getBodyInfo(self.robot, physicsClientId=self.client)[0].decode(): -1}
        self.joints = {}
        for j in range(pb.getNumJoints(self.robot, physicsClientId=self.client)):
            info = pb.getJointInfo(self.robot, j, physicsClientId=self.client)
            self.links[info[12].decode()] = j
            self.joints[info[1].decode()] = (j, info[8], info[9])

    def place(self, x: float, y: float, yaw: float, q: list[float]) -> None:
        pb.resetBasePositionAndOrientation(
            self.robot, (x, y, BASE_LINK_HEIGHT), pb.getQuaternionFromEuler((0, 0, yaw)),
            physicsClientId=self.client)
        for name, angle in zip(ARM_JOINTS, q, strict=True):
            pb.resetJointState(self.robot, self.joints[name][0], angle,
                               physicsClientId=self.client)

    def frame(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        state = pb.getLinkState(self.robot, self.links[link], computeForwardKinematics=True,
                                physicsClientId=self.client)
        rotation = np.array(pb.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), rotation

    def within_limits(self, q: list[float]) -> bool:
        return all(lo - 1e-9 <= a <= hi + 1e-9 for a, (_, lo, hi) in
                   zip(q, (self.joints[n] for n in ARM_JOINTS), strict=True))

    def touching(self) -> list[tuple[str, str]]:
        body = [n for n in self.links if n not in ARM_LINKS and n != "tcp"
                and not n.startswith("camera_color")]
        pairs = [(a, b) for a in ARM_LINKS[1:] for b in body]
        pairs += [(a, b) for i, a in enumerate(ARM_LINKS) for b in ARM_LINKS[i + 1:]
                  if abs(CHAIN[a] - CHAIN[b]) >= 2]
        hits = []
        for a, b in pairs:
            points = pb.getClosestPoints(self.robot, self.robot, 0.0, self.links[a],
                                         self.links[b], physicsClientId=self.client)
            if any(p[8] < 0.0 for p in points):
                hits.append((a, b))
        for link in ARM_LINKS[1:]:
            low, _ = pb.getAABB(self.robot, self.links[link], physicsClientId=self.client)
            if low[2] < 0.0:
                hits.append((link, "ground"))
        return hits


def footprint_clear(world, x: float, y: float, yaw: float) -> bool:
    """The bare Husky rectangle against trunks (circles), obstacles (boxes) and the bounds."""
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = FOOTPRINT_LENGTH / 2, FOOTPRINT_WIDTH / 2
    corners = np.array([[x + c * u - s * v, y + s * u + c * v]
                        for u in (-hl, hl) for v in (-hw, hw)])
    b = world.bounds
    if corners[:, 0].min() < b.x_min or corners[:, 0].max() > b.x_max \
            or corners[:, 1].min() < b.y_min or corners[:, 1].max() > b.y_max:
        return False
    for tree in world.trees:
        dx, dy = tree.trunk.position[0] - x, tree.trunk.position[1] - y
        u, v = c * dx + s * dy, -s * dx + c * dy
        if math.hypot(max(abs(u) - hl, 0.0), max(abs(v) - hw, 0.0)) <= tree.trunk.radius:
            return False
    for box in world.obstacles:
        bc, bs = math.cos(box.yaw), math.sin(box.yaw)
        other = np.array([[box.center[0] + bc * u - bs * v, box.center[1] + bs * u + bc * v]
                          for u in (-box.size[0] / 2, box.size[0] / 2)
                          for v in (-box.size[1] / 2, box.size[1] / 2)])
        if _overlap(corners, other, [(c, s), (-s, c), (bc, bs), (-bs, bc)]):
            return False
    return True


def _overlap(a: np.ndarray, b: np.ndarray, axes) -> bool:
    for axis in axes:
        pa, pb_ = a @ np.array(axis), b @ np.array(axis)
        if pa.max() < pb_.min() or pb_.max() < pa.min():
            return False
    return True


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("method", METHODS)
def test_every_grasp_checks_out_in_pybullet(plans, seed, method):
    world, fruits, by_method = plans[seed]
    plan = by_method[method]
    where = {f.id: np.array(f.position) for f in fruits}
    bullet = Bullet()
    checked = 0
    for station in plan.stations:
        x, y, yaw = station.base
        assert -math.pi - 1e-9 <= yaw <= math.pi + 1e-9, station.base
        assert footprint_clear(world, x, y, yaw), station.base
        for fruit_id, q in station.grasp_joints.items():
            bullet.place(x, y, yaw, q)
            tcp, tool = bullet.frame(TOOL_FRAME)
            origin, rotation = bullet.frame(ARM_BASE_FRAME)
            assert np.linalg.norm(tcp - where[fruit_id]) <= TCP_TOLERANCE_M, fruit_id
            # the row runs along x and the base faces it within the yaw limit, from either side
            into_row = np.array([0.0, math.copysign(1.0, math.sin(yaw)), 0.0])
            assert tool[:, 2] @ into_row >= math.cos(math.radians(APPROACH_CONE_DEG)) - 1e-3, \
                (fruit_id, "approaches from outside the cone")
            assert bullet.within_limits(q), fruit_id
            assert bullet.touching() == [], fruit_id
            assert (rotation.T @ (where[fruit_id] - origin))[0] >= 0.4 - 1e-6, fruit_id
            checked += 1
    assert checked == sum(len(s.fruit_ids) for s in plan.stations) > 0.6 * len(fruits)


