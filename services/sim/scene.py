"""Building a schemas.world.World in PyBullet: ground, trees, fruits and obstacles.

Everything is static (mass 0) and nothing is ever stepped by the physics engine: the robot is
moved kinematically and collisions are only detected. Collision groups decide who meets whom:
trunks, branches and obstacles stop the robot; foliage and fruits are seen by the camera and the
lidar but let the arm pass; the ground touches nothing (the wheels would always touch it).

Colours and fruit skins come from the world's `Appearance` (drawn from its seed); a backdrop
beyond the row gives the camera a varied background. The exact shapes the lidar sees are kept
too, for its own ray caster (services/sim/lidar.py).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.transform import Rotation

from schemas.world import Branch, Fruit, Obstacle, Tree, World
from services.sim.appearance import Appearance, draw_appearance

# Collision filter bits. A PyBullet ray belongs to group SOLID, so anything a ray must hit has
# SOLID in its mask.
SOLID, SOFT, ROBOT, GROUND = 1, 2, 4, 8
MASKS = {SOLID: SOLID | ROBOT, SOFT: SOLID, ROBOT: SOLID | ROBOT, GROUND: 0}

OBSTACLE = (0.55, 0.55, 0.55, 1.0)
WHITE = (1.0, 1.0, 1.0, 1.0)  # under a texture
GROUND_MARGIN_M = 5.0
GROUND_THICKNESS_M = 0.02
BACKDROP_DISTANCE_M = 4.0  # beyond each lane's outer bound
BACKDROP_HEIGHT_M = 6.0
WOOD = "wood"  # a trunk's or a branch's kind


@dataclass(frozen=True)
class Sphere:
    centre: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder with flat ends: `start` and `end` are the centres of its end caps."""

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius: float


@dataclass(frozen=True)
class Box:
    """A box turned by `yaw` about the vertical through its centre."""

    centre: tuple[float, float, float]
    half_extents: tuple[float, float, float]
    yaw: float


@dataclass
class Scene:
    """What was built: PyBullet body ids by what they are, and a name for each; and the exact
    shapes of what the lidar sees (groups SOLID and SOFT): leaves, trunks and branches,
    obstacles, and each fruit's radius (fruits move: their centres are the simulation's)."""

    names: dict[int, str] = field(default_factory=dict)
    solids: set[int] = field(default_factory=set)
    # what each solid is, for the judge's count of collisions: wood (trunks, branches) or the
    # obstacle's kind (post, crate)
    kinds: dict[int, str] = field(default_factory=dict)
    leaves: list[int] = field(default_factory=list)  # in the order of `spheres`
    fruits: dict[str, int] = field(default_factory=dict)
    appearance: Appearance | None = None
    spheres: list[Sphere] = field(default_factory=list)
    cylinders: list[Cylinder] = field(default_factory=list)
    boxes: list[Box] = field(default_factory=list)
    fruit_radii: dict[str, float] = field(default_factory=dict)


def set_group(client: BulletClient, body: int, group: int, link: int = -1) -> None:
    client.setCollisionFilterGroupMask(body, link, group, MASKS[group])


def _body(client: BulletClient, shape: int, visual: int, position, orientation=(0, 0, 0, 1)) -> int:
    return client.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape,
                                  baseVisualShapeIndex=visual, basePosition=list(position),
                                  baseOrientation=list(orientation))


def _sphere(client: BulletClient, center, radius: float, rgba) -> int:
    shape = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=radius)
    visual = client.createVisualShape(pybullet.GEOM_SPHERE, radius=radius, rgbaColor=rgba)
    return _body(client, shape, visual, center)


def _cylinder(client: BulletClient, center, radius: float, length: float, orientation,
              rgba) -> int:
    shape = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=radius, height=length)
    visual = client.createVisualShape(pybullet.GEOM_CYLINDER, radius=radius, length=length,
                                      rgbaColor=rgba)
    return _body(client, shape, visual, center, orientation)


def _box(client: BulletClient, center, size, yaw: float, rgba) -> int:
    half = [s / 2 for s in size]
    shape = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
    visual = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=rgba)
    return _body(client, shape, visual, center, Rotation.from_euler("z", yaw).as_quat())


def z_to(direction: np.ndarray) -> np.ndarray:
    """A quaternion (xyzw) turning +z onto `direction`."""
    rotation, _ = Rotation.align_vectors([direction], [[0.0, 0.0, 1.0]])
    return rotation.as_quat()


class SceneBuilder:
    def __init__(self, client: BulletClient) -> None:
        self.client = client
        self.scene = Scene()

    def build(self, world: World, appearance: Appearance | None = None) -> Scene:
        self.look = draw_appearance(world) if appearance is None else appearance
        self.scene.appearance = self.look
        self._leaves = iter(self.look.leaves)
        # TinyRenderer draws bodies in the order they were made and shades a pixel only where
        # it is nearer than what is drawn there: what hides the most goes first, the ground and
        # the backdrop, behind nearly everything, last. The images are the same in any order
        # (bit for bit); the renders took 9-13 % less than ground first (benchmarks/render.py).
        with tempfile.TemporaryDirectory(prefix="orchard-skins-") as folder:
            for fruit in world.fruits:
                self._fruit(fruit, Path(folder))
        for tree in world.trees:
            self._tree(tree)
        for obstacle in world.obstacles:
            self._obstacle(obstacle)
        self._ground(world)
        self._backdrop(world)
        return self.scene

    def _add(self, body: int, name: str, group: int) -> int:
        set_group(self.client, body, group)
        self.scene.names[body] = name
        if group == SOLID:
            self.scene.solids.add(body)
        return body

    def _ground(self, world: World) -> None:
        b = world.bounds
        size = (b.x_max - b.x_min + 2 * GROUND_MARGIN_M, b.y_max - b.y_min + 2 * GROUND_MARGIN_M,
                GROUND_THICKNESS_M)
        center = ((b.x_min + b.x_max) / 2, (b.y_min + b.y_max) / 2, -GROUND_THICKNESS_M / 2)
        self._add(_box(self.client, center, size, 0.0, self.look.soil), "ground", GROUND)

    def _backdrop(self, world: World) -> None:
        """A wall of distant colour beyond each lane, visual only: no ray or body meets it; the
        far side's views look back across the row at the near one."""
        b = world.bounds
        half = ((b.x_max - b.x_min) / 2 + 3 * GROUND_MARGIN_M, 0.05, BACKDROP_HEIGHT_M / 2)
        for side, y in (("far", b.y_max + BACKDROP_DISTANCE_M),
                        ("near", b.y_min - BACKDROP_DISTANCE_M)):
            visual = self.client.createVisualShape(pybullet.GEOM_BOX, halfExtents=list(half),
                                                   rgbaColor=list(self.look.backdrop))
            body = self.client.createMultiBody(baseMass=0, baseCollisionShapeIndex=-1,
                                               baseVisualShapeIndex=visual,
                                               basePosition=[(b.x_min + b.x_max) / 2, y, half[2]])
            self.scene.names[body] = f"backdrop/{side}"

    def _tree(self, tree: Tree) -> None:
        t = tree.trunk
        trunk = _cylinder(self.client, (*t.position, t.height / 2), t.radius, t.height,
                          (0, 0, 0, 1), self.look.bark)
        self._add(trunk, f"{tree.id}/trunk", SOLID)
        self.scene.kinds[trunk] = WOOD
        self.scene.cylinders.append(Cylinder((*t.position, 0.0), (*t.position, t.height), t.radius))
        for i, branch in enumerate(tree.branches):
            self._branch(branch, f"{tree.id}/branch_{i}")
        for i, leaf in enumerate(tree.foliage):
            self.scene.leaves.append(self._add(
                _sphere(self.client, leaf.center, leaf.radius, next(self._leaves)),
                f"{tree.id}/leaf_{i}", SOFT))
            self.scene.spheres.append(Sphere(leaf.center, leaf.radius))

    def _branch(self, branch: Branch, name: str) -> None:
        start, end = np.asarray(branch.start), np.asarray(branch.end)
        axis = end - start
        length = float(np.linalg.norm(axis))
        if length < 1e-6:
            return
        body = _cylinder(self.client, (start + end) / 2, branch.radius, length, z_to(axis),
                         self.look.bark)
        self._add(body, name, SOLID)
        self.scene.kinds[body] = WOOD
        self.scene.cylinders.append(Cylinder(branch.start, branch.end, branch.radius))

    def _fruit(self, fruit: Fruit, folder: Path) -> None:
        body = self._add(_sphere(self.client, fruit.position, fruit.radius, WHITE), fruit.id, SOFT)
        # PyBullet loads a texture from a file only; it keeps the pixels, not the file
        path = folder / f"{len(self.scene.fruits)}.png"
        cv2.imwrite(str(path), cv2.cvtColor(self.look.fruit_skins[fruit.id], cv2.COLOR_RGB2BGR))
        self.client.changeVisualShape(body, -1, textureUniqueId=self.client.loadTexture(str(path)))
        self.scene.fruits[fruit.id] = body
        self.scene.fruit_radii[fruit.id] = fruit.radius

    def _obstacle(self, obstacle: Obstacle) -> None:
        body = _box(self.client, obstacle.center, obstacle.size, obstacle.yaw, OBSTACLE)
        self._add(body, obstacle.id, SOLID)
        self.scene.kinds[body] = obstacle.kind
        half = (obstacle.size[0] / 2, obstacle.size[1] / 2, obstacle.size[2] / 2)
        self.scene.boxes.append(Box(obstacle.center, half, obstacle.yaw))


BOARD_WHITE = (0.95, 0.95, 0.95, 1.0)
BOARD_BLACK = (0.03, 0.03, 0.03, 1.0)
BOARD_THICKNESS_M = 0.004
_BOARD_INK_M = 0.0005  # the black squares stand this far off the white face


def checkerboard(client: BulletClient, position, quaternion_xyzw, columns: int, rows: int,
                 square_m: float) -> list[int]:
    """A thin checkerboard of `columns` x `rows` inner corners in OpenCV's board frame (origin at
    the first inner corner, z into the board, the pattern on the -z face): visual only, so it
    stops nothing and no ray sees it. Returns its bodies (white backing first)."""
    pose_rotation = Rotation.from_quat(quaternion_xyzw)
    origin = np.asarray(position, float)

    def place(local, half, rgba) -> int:
        visual = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=list(half),
                                          rgbaColor=rgba)
        return client.createMultiBody(baseMass=0, baseCollisionShapeIndex=-1,
                                      baseVisualShapeIndex=visual,
                                      basePosition=(origin + pose_rotation.apply(local)).tolist(),
                                      baseOrientation=list(quaternion_xyzw))

    # squares span [-1, columns] x [-1, rows] in square units; a square's margin around them
    width, height = (columns + 3) * square_m, (rows + 3) * square_m
    centre = ((columns - 1) / 2 * square_m, (rows - 1) / 2 * square_m, BOARD_THICKNESS_M / 2)
    bodies = [place(centre, (width / 2, height / 2, BOARD_THICKNESS_M / 2), BOARD_WHITE)]
    half = (square_m / 2, square_m / 2, _BOARD_INK_M / 2)
    for i in range(-1, columns):
        for j in range(-1, rows):
            if (i + j) % 2 == 0:
                local = ((i + 0.5) * square_m, (j + 0.5) * square_m, -_BOARD_INK_M / 2)
                bodies.append(place(local, half, BOARD_BLACK))
    return bodies
