"""The closed-loop final approach with the real simulator: its rendered images through the
shipped detector and the depth localiser, its camera as built (lens and mount errors), its
gripper judging the grasp. A fused estimate 4 cm off misses blind and is taken when servoed; a
fruit that has left the view ends the pick with its reason and no grasp."""

from __future__ import annotations

import numpy as np
import pytest

import description
from description.kinematics import base_in_map, nominal_camera_in_tcp, tcp_in_base
from services.harvest.config import DROP_JOINTS
from services.harvest.pick.grasp_pose import solve_grasp
from services.harvest.pick.scene import PlanningScene, map_to_arm_base, world_obstacles
from services.harvest.pick.sequence import Picker
from services.harvest.pick.servo import ServoSettings, Sighting, servo_view
from services.perception.detector.inference import Detector
from services.perception.localise import Rays, localise
from services.sim.config import CameraConfig
from services.sim.worldgen import generate_world

pytestmark = pytest.mark.integration
NOMINAL = CameraConfig()
OFFSET = np.array([0.0, 0.0, 0.04])  # the fused estimate, 4 cm above the fruit


class SimArm:
    """Jumps to each trajectory's end in the simulator; its gripper judges the grasp."""

    def __init__(self, sim) -> None:
        self.sim, self.grasps = sim, 0

    def joints(self) -> np.ndarray:
        return self.sim.robot.arm_positions()

    def move(self, trajectory) -> float:
        self.sim.robot.set_arm(trajectory.positions[-1])
        self.sim.scene_version += 1
        return float(trajectory.duration)

    def grasp(self) -> bool:
        self.grasps += 1
        return self.sim.grasp().holding is not None

    def release(self) -> bool:
        return self.sim.release().ok


class SimEye:
    """Perception's pipeline on the simulator's image: detect, localise through the nominal
    lens, place by the URDF's mount and the joints (what an uncalibrated robot knows)."""

    def __init__(self, sim, base) -> None:
        self.sim, self.base = sim, base
        self.detector = Detector()
        matrix = np.array([[NOMINAL.fx, 0, NOMINAL.cx], [0, NOMINAL.fy, NOMINAL.cy], [0, 0, 1]])
        self.rays = Rays(matrix, np.zeros(5), NOMINAL.width, NOMINAL.height)

    def locate(self) -> Sighting:
        capture, _ = self.sim.capture()
        camera = (base_in_map(self.base) @ tcp_in_base(self.sim.robot.arm_positions())
                  @ nominal_camera_in_tcp())
        points, ends = [], []
        for d in self.detector.detect(capture.rgb, ServoSettings().min_score):
            fruit = localise(d.box, capture.depth_m, self.rays)
            if fruit is not None:
                points.append(camera[:3, :3] @ fruit.centre + camera[:3, 3])
                continue
            row, col = int((d.box[1] + d.box[3]) / 2), int((d.box[0] + d.box[2]) / 2)
            ray = np.append(self.rays.xy[min(row, 479), min(col, 639)], 1.0)
            ends.append(camera[:3, 3] + camera[:3, :3] @ (ray / np.linalg.norm(ray)))
        origin = map_to_arm_base(camera[None, :3, 3], self.base)[0]
        return Sighting(list(map_to_arm_base(np.array(points).reshape(-1, 3), self.base)),
                        list(map_to_arm_base(np.array(ends).reshape(-1, 3), self.base) - origin),
                        origin)


@pytest.fixture
def setting(make_sim):
    """The simulator at tree1's nominal stop, its planning scene, and the first lane-side fruit
    the pick has a grasp and a servo view for (chosen by planning alone, not by outcome)."""
    world = generate_world(11)
    tree = world.trees[0]
    stop = tree.nominal_stop
    sim = make_sim(world.model_copy(update={"robot_start": stop}))
    scene = PlanningScene(world_obstacles(world.trees, world.obstacles, stop))
    stow = np.array(description.STOW_JOINTS)
    for fruit in world.fruits:
        if fruit.tree_id != tree.id or fruit.position[1] > tree.trunk.position[1]:
            continue
        link0 = map_to_arm_base(np.array([fruit.position]), stop)[0]
        grasp = solve_grasp(scene, link0 + OFFSET, stow)
        standoff = ServoSettings().standoffs_m[0]
        if grasp is not None and servo_view(scene, link0 + OFFSET, grasp.pose.approach,
                                            grasp.pre_grasp, standoff) is not None:
            return sim, scene, stop, fruit, link0
    pytest.fail("no lane-side fruit of tree1 has a grasp and a servo view")


def test_servoing_converges_on_a_fruit_the_fused_estimate_put_4_cm_off(setting) -> None:
    sim, scene, stop, fruit, link0 = setting
    picker = Picker(scene, np.array(DROP_JOINTS), servo=ServoSettings())
    outcome = picker.pick(SimArm(sim), link0 + OFFSET, eye=SimEye(sim, stop))
    assert outcome.harvested, outcome.reason
    assert sim.fruits.items[fruit.id].state == "harvested"
    assert outcome.correction_m is not None and outcome.correction_m > 0.025
    assert 1 <= outcome.captures <= ServoSettings().max_images


def test_without_servoing_the_same_estimate_closes_on_nothing(setting) -> None:
    sim, scene, _, fruit, link0 = setting
    outcome = Picker(scene, np.array(DROP_JOINTS)).pick(SimArm(sim), link0 + OFFSET)
    assert outcome.reason == "the gripper closed on nothing"
    assert sim.fruits.items[fruit.id].state == "on_tree"


def test_a_fruit_gone_from_view_is_an_outcome_with_its_reason_not_a_blind_grasp(setting) -> None:
    sim, scene, stop, fruit, link0 = setting
    gone = sim.fruits.items[fruit.id]  # it fell: on the ground, out of any servo view
    gone.state, gone.position = "dropped", np.array([gone.position[0], gone.position[1], 0.04])
    sim.client.resetBasePositionAndOrientation(gone.body, gone.position.tolist(), [0, 0, 0, 1])
    arm = SimArm(sim)
    outcome = Picker(scene, np.array(DROP_JOINTS), servo=ServoSettings()).pick(
        arm, link0, eye=SimEye(sim, stop))
    assert not outcome.harvested and outcome.lost_from_view, outcome.reason
    assert outcome.reason == "the fruit was lost from view on the final approach"
    assert arm.grasps == 0
