"""The contact queries the simulator skips (services/sim/clearance.py): the bound on how far the
robot's bounds move, against PyBullet's own AABBs, and the contacts of slow sweeps through the
solids, skipped queries included, against PyBullet's collision detection of the whole world."""

from __future__ import annotations

import numpy as np
import pytest

import description
from schemas.geometry import Pose2D
from schemas.world import Obstacle
from services.sim.clearance import RobotReach
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration

LIMITS = np.array(description.arm_joint_limits())


def _link_boxes(sim, links) -> np.ndarray:
    """(links, 2, 3): the links' AABBs as PyBullet has them now."""
    sim.robot.sync()
    return np.array([sim.client.getAABB(sim.robot.body, link) for link in links])


def _slack(bounds: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(links,): how far each link's box b leaves box a widened by its bound (> 0: outside)."""
    return np.maximum((a[:, 0] - bounds[:, None] - b[:, 0]).max(axis=1),
                      (b[:, 1] - a[:, 1] - bounds[:, None]).max(axis=1))


def _moves(rng: np.random.Generator):
    """Pose pairs: everything at once, small steps to far jumps; each arm joint alone and the
    base alone (where one term of the bound must carry the whole move)."""
    for scale in (0.01, 0.1, 0.5):
        for _ in range(20):
            base = Pose2D(x=rng.uniform(-1, 1), y=rng.uniform(-2, -1), yaw=rng.uniform(-3, 3))
            arm = rng.uniform(LIMITS[:, 0], LIMITS[:, 1])
            yield base, arm, Pose2D(x=base.x + scale * rng.normal(),
                                    y=base.y + scale * rng.normal(),
                                    yaw=base.yaw + scale * rng.normal()), np.clip(
                arm + scale * rng.normal(size=6), LIMITS[:, 0], LIMITS[:, 1])
    for joint in range(7):  # 6: the base turning in place
        for _ in range(20):
            base = Pose2D(x=0.0, y=-1.5, yaw=rng.uniform(-3, 3))
            arm = rng.uniform(LIMITS[:, 0] + 0.1, LIMITS[:, 1] - 0.1)
            turn = rng.choice([-1, 1]) * rng.uniform(0.02, 0.1)
            if joint == 6:
                yield base, arm, Pose2D(x=0.0, y=-1.5, yaw=base.yaw + turn), arm
            else:
                yield base, arm, base, arm + turn * np.eye(6)[joint]


def test_no_link_bound_moves_farther_than_the_displacement_bound(make_sim) -> None:
    sim = make_sim(one_tree_world())
    reach = RobotReach(sim.client, sim.robot.body, sim.robot.arm_indices)
    tightest = np.full(len(reach.links), np.inf)
    for base_a, arm_a, base_b, arm_b in _moves(np.random.default_rng(7)):
        sim.robot.set_base(base_a)
        sim.robot.set_arm(arm_a)
        before = _link_boxes(sim, reach.links)
        sim.robot.set_base(base_b)
        sim.robot.set_arm(arm_b)
        after = _link_boxes(sim, reach.links)
        bound = reach.displacement(base_a, arm_a, base_b, arm_b)
        slack = _slack(bound, before, after)
        assert np.all(slack <= 1e-9)
        moved = bound > 0
        tightest[moved] = np.minimum(tightest[moved], -slack[moved] / bound[moved])
    # a bound with slack to spare would skip less than it could: the moves came within a
    # third of it for every link (two thirds of the bound would fail above)
    assert np.all(tightest < 0.33), tightest.round(2)


@pytest.mark.parametrize("base", [Pose2D(x=2.0, y=-1.0, yaw=1.57), Pose2D(x=2.3, y=-1.1, yaw=2.0)])
def test_slow_sweeps_find_the_contacts_whole_world_detection_finds(make_sim, base) -> None:
    """Under the branch, beside the post: the arm sweeps from pose to pose in small steps, as
    a played motion moves between two states, so most queries are skipped."""
    post = Obstacle(id="post1", center=(2.9, -1.2, 0.5), size=(0.1, 0.1, 1.0))
    sim = make_sim(one_tree_world(obstacles=[post]))
    sim.robot.set_base(base)
    rng = np.random.default_rng(5)
    arm, touching = rng.uniform(LIMITS[:, 0], LIMITS[:, 1]), 0
    for _ in range(4):
        goal = rng.uniform(LIMITS[:, 0], LIMITS[:, 1])
        for step in np.linspace(arm, goal, 150):  # ~1-3 cm a step at the wrist
            sim.robot.set_arm(step)
            got = {(c.body_a, c.body_b) for c in sim._link_contacts()}
            sim.client.performCollisionDetection()
            expected = {(sim.robot.link_names[p[3]], sim.scene.names[p[2]])
                        for p in sim.client.getContactPoints(bodyA=sim.robot.body)
                        if p[2] in sim.scene.solids and p[8] <= 0.0}
            assert got == expected
            touching += bool(got)
        arm = goal
    assert touching >= 5  # the sweeps did meet the solids
    assert sim._clearance.skipped >= 100  # and queries were skipped on the way
