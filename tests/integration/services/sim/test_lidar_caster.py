"""The lidar's analytic ray caster against PyBullet's rayTestBatch (an independent computation)
in the generated default orchard, from poses that meet each kind of shape: a trunk close by, a
post, a crate turned about z, a fruit moved to lidar height, branches at the fan's height and
end-on, foliage, and tilted fans.

Bullet's ray test is not exact, so the two cannot agree ray for ray to 1 mm of range. What was
found (this orchard, 500 random clear poses, half of them tilted, 12,600 rays that hit): Bullet's
convex cast stops up to 1 mm off a surface, mostly before it, at most 0.35 mm (of range) past.
That is under 1 mm of range for 91 % of the rays, but far more for rays that graze a sphere or
a cylinder; and rays that pass within 1 mm of a shape's outline (0.4 %) it reports or misses
either way. Its collision margins do not show: box edges and cylinder rims are sharp to its
rays. So the test asks what that tolerance allows: each Bullet range lies between the exact
ranges against every shape grown by 1 mm and shrunk by 1 mm, and hit or miss agree on every ray
that passes a shape's outline by more than 1 mm.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.transform import Rotation

import description
from cli.world import DEFAULT_WORLD_SEED
from schemas.world import World
from services.sim.config import LidarConfig
from services.sim.lidar import LidarCaster, beam_angles
from services.sim.scene import SOFT, SOLID, Box, Cylinder, Scene, SceneBuilder, Sphere
from services.sim.worldgen import generate_world

pytestmark = pytest.mark.integration

BULLET_TOLERANCE_M = 0.001
LASER_XYZ = description.urdf_joints()["laser_joint"].xyz  # in base_link
LIDAR_HEIGHT_M = description.BASE_LINK_HEIGHT + LASER_XYZ[2]


class Pose(NamedTuple):
    position: np.ndarray
    quaternion: np.ndarray  # xyzw
    sees: str  # a body some of its rays must meet (names as in Scene.names)
    moved_fruits: dict[str, np.ndarray]  # fruit id: its centre for this pose


def _pose(
    position,
    yaw: float,
    sees: str,
    roll: float = 0.0,
    pitch: float = 0.0,
    moved_fruits: dict[str, np.ndarray] | None = None,
) -> Pose:
    quaternion = Rotation.from_euler("xyz", [roll, pitch, yaw]).as_quat()
    return Pose(np.array(position, float), quaternion, sees, moved_fruits or {})


def lidar_poses(world: World) -> dict[str, Pose]:
    """The poses compared, in the orchard of DEFAULT_WORLD_SEED."""
    trees = {t.id: t for t in world.trees}
    obstacles = {o.id: o for o in world.obstacles}
    start = world.robot_start  # facing +x
    lane = np.array([start.x + LASER_XYZ[0], start.y, LIDAR_HEIGHT_M])
    trunk = trees["tree3"].trunk
    post = obstacles["post4"]
    crate = obstacles["crate1"]
    before_crate = np.array(crate.center) + Rotation.from_euler("z", crate.yaw).apply(
        [0.0, crate.size[1] / 2 + 0.25, 0.0]
    )
    fruit = world.fruits[0]
    across = trees["tree3"].branches[1]  # towards the lane, nearly level
    across_middle = (np.array(across.start) + across.end) / 2
    # on the axis of a branch, 0.1 m beyond its end and looking back along it (a tilted fan):
    # the rays near the middle of the fan meet the end cap, those either side of them the side
    outwards = trees["tree4"].branches[0]
    axis = np.subtract(outwards.end, outwards.start) / np.linalg.norm(
        np.subtract(outwards.end, outwards.start)
    )
    facing_the_cap, _ = Rotation.align_vectors([-axis], [[1.0, 0.0, 0.0]])
    return {
        "lane": _pose(lane, 0.0, "tree1/trunk"),
        "near a trunk": _pose(
            (trunk.position[0], trunk.position[1] - trunk.radius - 0.15, LIDAR_HEIGHT_M),
            math.pi / 2,
            "tree3/trunk",
        ),
        "near a post": _pose((post.center[0] - 0.25, -0.3, LIDAR_HEIGHT_M), 0.5, post.id),
        "near a turned crate": _pose(
            (before_crate[0], before_crate[1], LIDAR_HEIGHT_M), crate.yaw - math.pi / 2, crate.id
        ),
        "a fruit at lidar height": _pose(
            lane, 0.0, fruit.id, moved_fruits={fruit.id: lane + np.array([0.45, 0.02, 0.005])}
        ),
        "a branch at lidar height": _pose(
            (across_middle[0], -0.6, across_middle[2]), math.pi / 2, "tree3/branch_1"
        ),
        "a branch's end cap": Pose(
            np.array(outwards.end) + 0.1 * axis, facing_the_cap.as_quat(), "tree4/branch_0", {}
        ),
        "in the canopy": _pose((8.4, -0.45, 1.1), 0.2, "tree4/leaf_12"),
        "tilted down": _pose(
            (3.0, -1.2, LIDAR_HEIGHT_M), 0.4, "tree3/trunk", roll=0.06, pitch=0.05
        ),
        "tilted up": _pose(
            (9.0, -1.3, LIDAR_HEIGHT_M), 2.6, "tree3/leaf_4", roll=-0.05, pitch=-0.2
        ),
    }


def bullet_scan(
    client: BulletClient, config: LidarConfig, position: np.ndarray, quaternion: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The same fan cast with PyBullet's rayTestBatch against the world's collision groups:
    its ranges (range_max + 1 where none is seen), and the body each ray met (-1: none)."""
    angles = beam_angles(config)
    local = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    ends = position + Rotation.from_quat(quaternion).apply(local) * config.range_max
    starts = np.broadcast_to(position, ends.shape)
    hits = client.rayTestBatch(starts.tolist(), ends.tolist(), collisionFilterMask=SOLID | SOFT)
    bodies = np.array([h[0] for h in hits])
    ranges = np.array([h[2] if h[0] >= 0 else np.inf for h in hits]) * config.range_max
    ranges[~np.isfinite(ranges) | (ranges < config.range_min)] = config.range_max + 1.0
    return ranges, bodies


def grown(scene: Scene, by: float) -> Scene:
    """The scene's shapes grown by `by` metres all round (shrunk where it is negative)."""

    def cylinder(c: Cylinder) -> Cylinder:
        start, end = np.array(c.start), np.array(c.end)
        axis = (end - start) / np.linalg.norm(end - start)
        return Cylinder(tuple(start - by * axis), tuple(end + by * axis), c.radius + by)

    return dataclasses.replace(
        scene,
        spheres=[Sphere(s.centre, s.radius + by) for s in scene.spheres],
        cylinders=[cylinder(c) for c in scene.cylinders],
        boxes=[Box(b.centre, tuple(h + by for h in b.half_extents), b.yaw) for b in scene.boxes],
        fruit_radii={i: r + by for i, r in scene.fruit_radii.items()},
    )


class Orchard(NamedTuple):
    world: World
    client: BulletClient
    scene: Scene
    config: LidarConfig


@pytest.fixture(scope="module")
def orchard() -> Iterator[Orchard]:
    world = generate_world(DEFAULT_WORLD_SEED)
    client = BulletClient(pybullet.DIRECT)
    yield Orchard(world, client, SceneBuilder(client).build(world), LidarConfig())
    client.disconnect()


def _clearance(orchard: Orchard, point: np.ndarray, up_to: float = 1.0) -> float:
    """How far `point` is from the nearest body (up to `up_to`), by Bullet's distance query."""
    client, radius = orchard.client, 1e-4
    shape = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=radius)
    probe = client.createMultiBody(0, shape, -1, point.tolist())
    try:
        return min(
            (
                p[8] + radius
                for body in orchard.scene.names
                for p in client.getClosestPoints(probe, body, distance=up_to)
            ),
            default=up_to,
        )
    finally:
        client.removeBody(probe)


@pytest.mark.parametrize("name", list(lidar_poses(generate_world(DEFAULT_WORLD_SEED))))
def test_caster_agrees_with_bullet_to_its_tolerance(orchard: Orchard, name: str) -> None:
    pose = lidar_poses(orchard.world)[name]
    config, scene, client = orchard.config, orchard.scene, orchard.client
    # ranges under range_min read as no return: every shape must be farther than that
    assert _clearance(orchard, pose.position) > config.range_min + 2 * BULLET_TOLERANCE_M
    on_trees = {f.id: np.array(f.position) for f in orchard.world.fruits}
    centres = on_trees | pose.moved_fruits
    try:
        for fruit_id, centre in pose.moved_fruits.items():
            client.resetBasePositionAndOrientation(
                scene.fruits[fruit_id], centre.tolist(), [0, 0, 0, 1]
            )
        bullet, bodies = bullet_scan(client, config, pose.position, pose.quaternion)
    finally:
        for fruit_id in pose.moved_fruits:
            client.resetBasePositionAndOrientation(
                scene.fruits[fruit_id], on_trees[fruit_id].tolist(), [0, 0, 0, 1]
            )
    assert pose.sees in {scene.names[b] for b in bodies if b >= 0}

    def ranges(caster_scene: Scene) -> np.ndarray:
        scan = LidarCaster(caster_scene, config).cast(pose.position, pose.quaternion, centres)
        np.testing.assert_array_equal(scan.angles, beam_angles(config))
        return np.where(scan.ranges > config.range_max, np.inf, scan.ranges)

    exact = ranges(scene)
    outer = ranges(grown(scene, BULLET_TOLERANCE_M))
    inner = ranges(grown(scene, -BULLET_TOLERANCE_M))
    bullet = np.where(bullet > config.range_max, np.inf, bullet)
    between = (outer <= bullet + 1e-9) & (bullet <= inner + 1e-9)
    assert between.all(), (
        f"rays {np.nonzero(~between)[0].tolist()}: Bullet "
        f"{bullet[~between]}, exact {exact[~between]}"
    )
    # hit or miss alike, but for rays that pass within 1 mm of a shape's outline
    outline = np.isfinite(outer) & np.isinf(inner)
    np.testing.assert_array_equal(np.isfinite(exact)[~outline], np.isfinite(bullet)[~outline])
