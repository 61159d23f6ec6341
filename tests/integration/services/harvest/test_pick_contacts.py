"""One pick played step by step in the simulator, its contacts judged as a mission's are: a
branch lies across the straight joint-space path from the stowed arm to the pre-grasp. The pick
plans around it and touches no wood; with the branches left out of its collision scene (a
planted fault) it goes straight through, and the judge counts the collision."""

from __future__ import annotations

import math

import numpy as np
import pytest

import description
import services.harvest.pick.scene as pick_scene
from evaluation.contact_events import ContactEvents, contact_figures
from schemas.base import Header, Time
from schemas.geometry import Pose2D
from schemas.sim import Contacts
from schemas.world import Bounds, Branch, Canopy, Fruit, Tree, Trunk, World
from services.harvest.config import DROP_JOINTS
from services.harvest.pick.grasp_pose import solve_grasp
from services.harvest.pick.scene import PlanningScene, map_to_arm_base
from services.harvest.pick.sequence import Picker

pytestmark = pytest.mark.integration

STOP = Pose2D(x=2.0, y=-1.2, yaw=math.pi / 2)
FRUIT = (2.1, -0.35, 1.0)
STATE_STEPS = 4  # the simulator's node publishes contacts with each state: 25 Hz, 0.01 s steps


def _world(branches: list[Branch]) -> World:
    tree = Tree(id="tree1", trunk=Trunk(position=(2.0, 0.0), radius=0.1, height=2.0),
                canopy=Canopy(center=(2.0, 0.0, 1.6), radii=(0.8, 0.8, 0.6)),
                branches=branches, foliage=[], nominal_stop=STOP)
    return World(name="branch-across", seed=0,
                 bounds=Bounds(x_min=-5.0, x_max=8.0, y_min=-4.0, y_max=3.0),
                 robot_start=STOP, trees=[tree],
                 fruits=[Fruit(id="apple", tree_id="tree1", position=FRUIT, radius=0.04)])


def _branch_across_the_straight_path(make_sim) -> Branch:
    """A branch through where the flange passes halfway along the straight joint path from
    the stowed arm to the pre-grasp, across that path, level."""
    bare = _world([])
    stow = np.array(description.STOW_JOINTS)
    fruit = map_to_arm_base(np.array([FRUIT]), STOP)[0]
    scene = PlanningScene(pick_scene.world_obstacles(bare.trees, bare.obstacles, STOP))
    grasp = solve_grasp(scene, fruit, stow)
    assert grasp is not None
    probe = make_sim(bare)
    flange = []
    for share in (0.4, 0.5, 0.6):
        probe.robot.set_arm(stow + share * (grasp.pre_grasp - stow))
        flange.append(probe.robot.link_pose(description.GRIPPER_LINK)[0])
    heading = flange[2] - flange[0]
    across = np.array([heading[1], -heading[0], 0.0]) / math.hypot(heading[0], heading[1])
    return Branch(start=tuple(flange[1] - 0.25 * across), end=tuple(flange[1] + 0.25 * across),
                  radius=0.025)


class SteppedArm:
    """Plays each trajectory in the simulator step by step, handing the contacts to the judge's
    events at the state rate, as the node publishes them."""

    def __init__(self, sim) -> None:
        self.sim, self.events, self._steps = sim, ContactEvents(), 0

    def joints(self) -> np.ndarray:
        return self.sim.robot.arm_positions()

    def move(self, trajectory) -> float:
        if len(trajectory.times) < 2:
            return 0.0
        motion = self.sim.start_arm(trajectory.goal_points())
        while not motion.done:
            self.sim.step()
            self._steps += 1
            if self._steps % STATE_STEPS == 0:
                self._publish()
        return float(trajectory.duration)

    def _publish(self) -> None:
        contacts = self.sim.contacts()
        if contacts:
            header = Header(stamp=Time(sec=0, nsec=0), source="sim", sequence=self._steps)
            self.events.add(Contacts(header=header, sim_time=self.sim.time, contacts=contacts))

    def grasp(self) -> bool:
        return self.sim.grasp().holding is not None

    def release(self) -> bool:
        return self.sim.release().ok


def _pick(make_sim, world: World) -> tuple[bool, dict]:
    sim = make_sim(world)
    arm = SteppedArm(sim)
    scene = PlanningScene(pick_scene.world_obstacles(world.trees, world.obstacles, STOP))
    fruit = map_to_arm_base(np.array([FRUIT]), STOP)[0]
    outcome = Picker(scene, np.array(DROP_JOINTS)).pick(arm, fruit)
    return outcome.harvested, contact_figures(arm.events.events())


def test_a_pick_plans_around_a_branch_and_touches_no_wood(make_sim) -> None:
    world = _world([_branch_across_the_straight_path(make_sim)])
    harvested, figures = _pick(make_sim, world)
    assert harvested and figures["collisions"] == 0, figures["contacts"]


def test_without_the_branches_in_its_scene_the_pick_hits_the_branch(make_sim,
                                                                    monkeypatch) -> None:
    world = _world([_branch_across_the_straight_path(make_sim)])
    whole = pick_scene.world_obstacles
    monkeypatch.setattr(pick_scene, "world_obstacles", lambda trees, obstacles, base: [
        rod for rod in whole(trees, obstacles, base) if "/branch_" not in rod.name])
    _, figures = _pick(make_sim, world)
    assert figures["collisions"] >= 1
    wood = [e for e in figures["contacts"] if e["kind"] == "wood"]
    assert wood and {e["body"] for e in wood} == {"tree1/branch_0"}
