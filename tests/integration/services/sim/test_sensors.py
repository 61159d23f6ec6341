"""The simulator's world and sensors in PyBullet (DIRECT): camera, lidar, contacts, gripper."""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest

import description
from schemas.geometry import Pose2D
from schemas.world import Fruit, Obstacle
from services.sim.config import CameraConfig
from services.sim.frames import Transform
from services.sim.fruits import BIN_DROP_HEIGHT_M
from services.sim.simulator import Simulator
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration


def _optical(sim: Simulator) -> Transform:
    return Transform.from_pose(*sim.robot.link_pose(description.CAMERA_OPTICAL_FRAME))


def test_camera_projects_a_sphere_where_the_pinhole_model_says(make_sim) -> None:
    ideal = CameraConfig(ideal=True)  # the nominal pinhole and mount exactly (test_lens.py)
    probe = make_sim(one_tree_world(fruits=[]), camera=ideal)
    camera = _optical(probe)  # the stowed camera looks ahead along +x
    in_camera = np.array([0.12, -0.08, 1.5])  # right of and above the optical axis
    centre = camera.apply(in_camera)
    radius = 0.05
    sim = make_sim(one_tree_world(fruits=[
        Fruit(id="probe", tree_id="tree1", position=tuple(centre), radius=radius)]),
        camera=ideal)
    capture, pose = sim.capture()
    assert capture.rgb.shape == (480, 640, 3)
    np.testing.assert_allclose(pose.translation, camera.translation, atol=1e-9)

    # the sphere's silhouette from depth (shading darkens its lower half, so colour would bias
    # the centroid); nothing else in view is within 2 m
    near = (capture.depth_m > 0) & (capture.depth_m < 2.0)
    rows, cols = np.nonzero(near)
    assert len(rows) > 50
    mean_rgb = capture.rgb[near].mean(axis=0)
    assert mean_rgb[0] > 2 * mean_rgb[1] and mean_rgb[0] > 2 * mean_rgb[2]  # it is the red fruit
    c = sim.config.camera
    expected_u = c.fx * in_camera[0] / in_camera[2] + c.cx
    expected_v = c.fy * in_camera[1] / in_camera[2] + c.cy
    assert cols.mean() == pytest.approx(expected_u, abs=1.0)  # OpenCV: pixel i centred on i
    assert rows.mean() == pytest.approx(expected_v, abs=1.0)

    distance = np.linalg.norm(in_camera)  # the ray through the centre meets the near surface
    expected_depth = (distance - radius) * in_camera[2] / distance
    depth = capture.depth_m[round(expected_v), round(expected_u)]
    assert depth == pytest.approx(expected_depth, abs=0.01)
    assert capture.depth_m[5, 5] == 0.0  # sky: no depth


def test_lidar_measures_the_trunk_and_ignores_the_robot(make_sim) -> None:
    sim = make_sim(one_tree_world(start=Pose2D(x=0.0, y=0.0, yaw=0.0)))
    scan = sim.scan()
    ahead = int(np.argmin(np.abs(scan.angles)))
    laser_x = description.urdf_joints()["laser_joint"].xyz[0]
    assert scan.angles[ahead] == pytest.approx(0.0)
    assert scan.ranges[ahead] == pytest.approx(2.0 - 0.1 - laser_x, abs=0.005)
    lidar = sim.config.lidar
    assert scan.ranges[0] == lidar.range_max + 1 and scan.ranges[-1] == lidar.range_max + 1


def test_contacts_report_the_chassis_against_a_post_and_foliage_apart(make_sim) -> None:
    post = Obstacle(id="post1", kind="post", center=(0.55, 0.0, 0.5), size=(0.2, 0.2, 1.0))
    # a world file may not start the robot in a post (schemas.world refuses it): put it there
    sim = make_sim(one_tree_world(obstacles=[post]))
    sim.robot.set_base(Pose2D(x=0.0, y=0.0, yaw=0.0))
    contacts = sim.contacts()
    assert contacts and {(c.body_b, c.kind) for c in contacts} == {("post1", "post")}
    assert "base_link" in {c.body_a for c in contacts}
    assert max(c.penetration_m for c in contacts) > 0.01
    # the upright arm (0.39 m ahead of the base) in a leaf at (2.3, 0, 1.8): a contact of its
    # own kind, which stops nothing
    sim.robot.set_base(Pose2D(x=1.91, y=0.0, yaw=0.0))
    sim.robot.set_arm([0.0] * 6)
    sim.scene_version += 1  # moved by hand: a step would count it
    leaves = {(c.body_b, c.kind) for c in sim.contacts() if c.body_b.startswith("tree1/leaf")}
    assert leaves and {kind for _, kind in leaves} == {"foliage"}
    assert not any(c.blocked for c in sim.contacts())


def _fruit_at_tcp(sim_world_maker, offset=(0.0, 0.0, 0.0)) -> Simulator:
    probe = sim_world_maker(one_tree_world(fruits=[]))
    tcp = Transform.from_pose(*probe.robot.link_pose(description.TOOL_FRAME))
    fruit = Fruit(id="apple", tree_id="tree1", position=tuple(tcp.apply(offset)), radius=0.04)
    return sim_world_maker(one_tree_world(fruits=[fruit]))


def test_grasp_fails_beyond_the_fingers_and_says_how_far(make_sim) -> None:
    sim = _fruit_at_tcp(make_sim, offset=(0.0, 0.0, 0.05))
    outcome = sim.grasp()
    assert not outcome.ok and "apple" in outcome.reason and "+0.050 m" in outcome.reason
    assert "apple" not in outcome.public
    assert sim.fruits.items["apple"].state == "on_tree"


def test_grasped_fruit_follows_the_tcp_and_drops_off_the_bin(make_sim) -> None:
    sim = _fruit_at_tcp(make_sim, offset=(0.0, 0.01, 0.01))
    assert sim.grasp().ok and sim.fruits.holding == "apple"
    assert not sim.grasp().ok  # one at a time
    sim.command_base(0.5, 0.0)
    for _ in range(100):
        sim.step()
    sim.place_bodies()  # PyBullet is read here directly, as a render would read it
    tcp = Transform.from_pose(*sim.robot.link_pose(description.TOOL_FRAME))
    body_position, _ = sim.client.getBasePositionAndOrientation(sim.scene.fruits["apple"])
    # the fingers closed along tcp y: it rides on their mid-plane
    np.testing.assert_allclose(body_position, tcp.apply((0.0, 0.0, 0.01)), atol=1e-6)
    outcome = sim.release()
    apple = sim.fruits.items["apple"]
    assert outcome.ok and apple.state == "dropped" and apple.position[2] == pytest.approx(0.04)
    assert not sim.release().ok


def _arm_over_bin(sim: Simulator) -> None:
    """Use PyBullet's IK to put the tcp 0.15 m above the bin's middle, pointing down."""
    box = description.bin_box()
    bin_pose = Transform.from_pose(*sim.robot.link_pose(description.BIN_LINK))
    target = bin_pose.apply((box.xyz[0], box.xyz[1], box.size[2] + 0.15))
    down = pybullet.getQuaternionFromEuler((math.pi, 0.0, 0.0))
    tcp = sim.robot.links[description.TOOL_FRAME]
    solution = sim.client.calculateInverseKinematics(sim.robot.body, tcp, target.tolist(), down,
                                                     maxNumIterations=500,
                                                     residualThreshold=1e-6)
    movable = [i for i in range(sim.client.getNumJoints(sim.robot.body))
               if sim.client.getJointInfo(sim.robot.body, i)[2] != pybullet.JOINT_FIXED]
    arm = [solution[movable.index(i)] for i in sim.robot.arm_indices]
    sim.robot.set_arm(arm)
    reached = sim.robot.link_pose(description.TOOL_FRAME)[0]
    np.testing.assert_allclose(reached, target, atol=0.01)
    assert box.size[2] + 0.15 < box.size[2] + BIN_DROP_HEIGHT_M


def test_release_over_the_bin_harvests_and_the_fruit_rides_along(make_sim) -> None:
    sim = _fruit_at_tcp(make_sim)
    assert sim.grasp().ok
    _arm_over_bin(sim)
    outcome = sim.release()
    apple = sim.fruits.items["apple"]
    assert outcome.ok and apple.state == "harvested" and sim.fruits.holding is None
    before = apple.position.copy()
    sim.command_base(1.0, 0.0)
    for _ in range(100):
        sim.step()
    sim.place_bodies()  # where a reader of the fruits' truth finds them
    moved = apple.position - before
    assert moved[0] == pytest.approx(sim.drive.pose.x - 0.0, abs=1e-6)


def test_contacts_are_the_touching_pairs_whole_world_detection_finds(make_sim) -> None:
    """The pairwise query near the robot against PyBullet's collision detection of the whole
    world (an independent computation): the same link-solid pairs touch, for arm poses that
    swing through the branch, the trunk and the post."""
    post = Obstacle(id="post1", center=(2.9, -1.2, 0.5), size=(0.1, 0.1, 1.0))
    sim = make_sim(one_tree_world(obstacles=[post]))
    sim.robot.set_base(Pose2D(x=2.0, y=-1.0, yaw=1.57))  # under the branch, beside the post
    rng = np.random.default_rng(3)
    limits = np.array(description.arm_joint_limits())
    touching = 0
    for _ in range(40):
        sim.robot.set_arm(rng.uniform(limits[:, 0], limits[:, 1]).tolist())
        got = {(c.body_a, c.body_b) for c in sim._link_contacts()}
        sim.client.performCollisionDetection()
        expected = {(sim.robot.link_names[p[3]], sim.scene.names[p[2]])
                    for p in sim.client.getContactPoints(bodyA=sim.robot.body)
                    if p[2] in sim.scene.solids and p[8] <= 0.0}
        assert got == expected
        touching += bool(got)
    assert touching >= 5  # the poses did meet the solids
