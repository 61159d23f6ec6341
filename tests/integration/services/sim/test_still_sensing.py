"""A still robot's scan, contacts and carried fruits are reused, not sensed again: the readings
must be exactly what sensing every step gives, through driving, stopping, arm motion, a grasp
and a release, and a fruit put in the bin while nothing moves must be placed at once."""

from __future__ import annotations

import numpy as np
import pytest

import description
from schemas.world import Fruit
from services.sim.frames import Transform
from services.sim.simulator import Simulator
from tests.integration.services.sim.test_sensors import _arm_over_bin
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration


def _twins(make_sim) -> tuple[Simulator, Simulator]:
    """The same world with a fruit at the tcp, sensed every step and reused while still."""
    probe = make_sim(one_tree_world(fruits=[]))
    tcp = Transform.from_pose(*probe.robot.link_pose(description.TOOL_FRAME))
    world = one_tree_world(fruits=[Fruit(id="apple", tree_id="tree1",
                                         position=tuple(tcp.apply((0, 0, 0))), radius=0.04)])
    return (make_sim(world, reuse_still_sensing=False),
            make_sim(world, reuse_still_sensing=True))


def _readings(sim: Simulator) -> tuple:
    sim.place_bodies()  # PyBullet is read here directly, as a render would read it
    apple = sim.client.getBasePositionAndOrientation(sim.scene.fruits["apple"])[0]
    return (sim.scan().ranges.tolist(), [c.model_dump() for c in sim.contacts()],
            sim.fruits.items["apple"].position.tolist(), list(apple))


def _script(sim: Simulator) -> list:
    """Still, grasp, drive, come to rest, swing the arm (the fruit in the gripper), still."""
    seen = []

    def run(steps: int) -> None:
        for i in range(steps):
            sim.step()
            if i % 5 == 0:
                seen.append(_readings(sim))

    run(20)
    assert sim.grasp().ok
    run(10)
    sim.command_base(0.4, 0.2)
    run(60)  # the command times out after 0.5 s of simulated time: the base slows to rest
    run(40)
    turned = sim.robot.arm_positions() + np.array([0.4, -0.2, 0.2, 0.0, 0.3, 0.0])
    motion = sim.start_arm([turned.tolist()])
    while not motion.done:
        run(5)
    run(20)
    return seen


def test_reused_readings_are_the_ones_sensing_every_step_gives(make_sim) -> None:
    every_step, reused = _twins(make_sim)
    expected, got = _script(every_step), _script(reused)
    assert len(got) == len(expected) > 40
    for i, (want, have) in enumerate(zip(expected, got, strict=True)):
        assert have == want, i
    # the script did move what the readings see: the scan and the fruit
    assert expected[0][0] != expected[-1][0] and expected[0][2] != expected[-1][2]


def test_a_fruit_released_into_the_bin_while_still_is_placed_at_once(make_sim) -> None:
    _, sim = _twins(make_sim)
    assert sim.grasp().ok
    _arm_over_bin(sim)
    for _ in range(10):  # still: these steps reuse what was sensed
        sim.step()
    outcome = sim.release()
    apple = sim.fruits.items["apple"]
    body = sim.client.getBasePositionAndOrientation(sim.scene.fruits["apple"])[0]
    assert outcome.ok and apple.state == "harvested"
    bin_pose = Transform.from_pose(*sim.robot.link_pose(description.BIN_LINK))
    resting = bin_pose.apply(apple.offset)  # on the bin's floor, not where the tcp let go
    np.testing.assert_allclose(apple.position, resting, atol=1e-9)
    np.testing.assert_allclose(body, resting, atol=1e-9)
