"""The gripper's jaws and the fruits an approach pushes, in PyBullet (DIRECT): a grasp holds only
a fruit between the fingers, and a fruit the fingers sweep through is pushed off its tree."""

from __future__ import annotations

import numpy as np
import pytest

import description
from schemas.world import Fruit
from services.sim.config import SimConfig
from services.sim.frames import Transform
from services.sim.simulator import Simulator
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration

GRASP_JOINTS = (0.0, 0.3, -1.6, 0.0, -0.3, 0.0)  # the tcp ahead of the base, approach ~ +x
APPROACH_M = 0.05  # the pick's pre-grasp offset (pick/grasp_pose.py)
RADIUS = 0.04


def _tcp(sim: Simulator) -> Transform:
    return Transform.from_pose(*sim.robot.link_pose(description.TOOL_FRAME))


def _pre_grasp(sim: Simulator, grasp: Transform) -> list[float]:
    """Joints that put the tcp APPROACH_M back along its approach axis from `grasp`, turned
    alike (PyBullet's IK, from the grasp's joints)."""
    target = grasp.apply((0.0, 0.0, -APPROACH_M))
    tcp = sim.robot.links[description.TOOL_FRAME]
    solution = sim.client.calculateInverseKinematics(
        sim.robot.body, tcp, target.tolist(), grasp.quaternion.tolist(),
        maxNumIterations=500, residualThreshold=1e-7)
    arm = list(solution[:6])  # the six arm joints are the URDF's only movable ones
    sim.robot.set_arm(arm)
    np.testing.assert_allclose(_tcp(sim).translation, target, atol=1e-3)
    return arm


def _world_with(fruits_in_tcp: dict[str, tuple[float, float, float]]):
    """The one-tree world with fruits placed in the grasp pose's tcp frame, and that frame."""
    probe = Simulator(one_tree_world(fruits=[]), SimConfig(world="unused", state_file=None))
    probe.robot.set_arm(GRASP_JOINTS)
    grasp = _tcp(probe)
    pre = _pre_grasp(probe, grasp)
    probe.close()
    fruits = [Fruit(id=name, tree_id="tree1", position=tuple(grasp.apply(at)), radius=RADIUS)
              for name, at in fruits_in_tcp.items()]
    return one_tree_world(fruits=fruits), pre


def _approach(make_sim, fruits_in_tcp) -> Simulator:
    """The arm from the pre-grasp to the grasp pose, played step by step."""
    world, pre = _world_with(fruits_in_tcp)
    sim = make_sim(world)
    sim.robot.set_arm(pre)
    motion = sim.start_arm([GRASP_JOINTS])
    while not motion.done:
        sim.step()
    np.testing.assert_allclose(sim.robot.arm_positions(), GRASP_JOINTS, atol=1e-9)
    return sim


@pytest.mark.parametrize(("at", "held"), [
    ((0.0, 0.0, 0.0), True),  # centred in the jaws
    ((0.0, 0.0, 0.025), True),  # near the fingers' tips, still between them
    ((0.6 * RADIUS, 0.0, 0.0), False),  # 0.6 radii beside the centre, across the axis
    ((0.0, 0.6 * RADIUS, 0.0), False),  # the same along the closing direction
    ((0.0, 0.0, 0.04), False),  # beyond the fingers' depth (their tips at +0.03)
    ((0.0, 0.0, -0.03), False),  # behind the palm's face (at -0.02)
])
def test_a_grasp_holds_only_a_fruit_between_the_fingers(make_sim, at, held) -> None:
    world, _ = _world_with({"apple": at})
    sim = make_sim(world)
    sim.robot.set_arm(GRASP_JOINTS)
    outcome = sim.grasp()
    assert outcome.ok is held and (sim.fruits.holding == "apple") is held
    assert "apple" not in outcome.public  # what a contact sensor could tell
    if not held:
        assert "apple" in outcome.reason and sim.fruits.items["apple"].state == "on_tree"


def test_an_approach_through_a_neighbour_knocks_it_off_and_leaves_the_target(make_sim) -> None:
    # the neighbour's centre 4.5 cm beside the axis, along the closing direction: a finger
    # (3.3-4.5 cm off the axis) sweeps through it
    sim = _approach(make_sim, {"target": (0.0, 0.0, 0.0), "neighbour": (0.0, 0.045, 0.0)})
    neighbour, target = sim.fruits.items["neighbour"], sim.fruits.items["target"]
    assert neighbour.state == "dropped" and neighbour.position[2] == pytest.approx(RADIUS)
    assert sim.client.getBasePositionAndOrientation(neighbour.body)[0][2] == pytest.approx(
        RADIUS)
    # the target was in the jaws' mouth all the way: not pushed, and grasped
    assert target.state == "on_tree" and not target.pushed.any()
    assert sim.grasp().ok and sim.fruits.holding == "target"


def test_an_approach_5_cm_clear_of_a_neighbour_leaves_it_where_it_hangs(make_sim) -> None:
    clear = 0.045 + RADIUS + 0.05  # the finger's outer face 5 cm from its skin
    sim = _approach(make_sim, {"target": (0.0, 0.0, 0.0), "neighbour": (0.0, clear, 0.0)})
    neighbour = sim.fruits.items["neighbour"]
    assert neighbour.state == "on_tree" and not neighbour.pushed.any()
    np.testing.assert_allclose(neighbour.position, neighbour.fruit.position)
    assert not [c for c in sim.contacts() if c.body_b == "neighbour"]


def test_a_shallow_push_moves_the_fruit_out_and_reports_the_contact(make_sim) -> None:
    # 1 cm into the finger's outer face at the grasp pose: pushed out (along +y), not fallen
    sim = _approach(make_sim, {"neighbour": (0.0, 0.045 + RADIUS - 0.01, 0.0)})
    neighbour = sim.fruits.items["neighbour"]
    assert neighbour.state == "on_tree"
    away = _tcp(sim).matrix[:, 1]  # the tcp's y axis in the world
    assert float(neighbour.pushed @ away) == pytest.approx(0.01, abs=2e-3)
    assert np.linalg.norm(neighbour.pushed) < sim.config.push_drop_m
    touching = [c for c in sim.contacts() if c.body_b == "neighbour"]
    assert touching and {c.kind for c in touching} == {"fruit"}
    assert {c.body_a for c in touching} == {description.GRIPPER_LINK}
