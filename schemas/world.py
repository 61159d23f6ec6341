"""The world file: an orchard row the simulator builds and the planners read.

Positions are in the `map` frame (metres, z up, ground at z = 0). Fruits are ground truth: only the
simulator and the evaluation tools read them; no planning service may.

A world file is checked strictly (a number is a JSON number, never a string or a boolean; every
number finite), within the limits below (what the fleet can build, grid and log in reasonable time
and memory), and geometrically (the robot's start and every nominal stop clear of trunks and
obstacles and inside the bounds). Every service reads the world through `load_world`, so they all
refuse what `orchard world check` refuses.
"""

from __future__ import annotations

import math
import unicodedata
from pathlib import Path
from typing import Annotated, Any, Self

from pydantic import AfterValidator, Field, ValidationError, model_validator

from schemas.base import Strict
from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_MARGIN_M, FOOTPRINT_WIDTH
from schemas.geometry import Pose2D, wrap_angle
from schemas.shapes import Box, Circle
from schemas.text import read_text_file, shorten

WORLD_FORMAT = "orchard-world/1"

# --- limits: what the fleet can run (documented in docs/operations.md, "The world file's limits")
MAX_WORLD_FILE_BYTES = 16 * 1024 * 1024  # a world at every count limit is about 1.5 MB
MAX_TREES = 50
MAX_FRUITS = 1000
MAX_OBSTACLES = 200
MAX_BRANCHES_PER_TREE = 20
MAX_LEAVES_PER_TREE = 50
# The simulator builds a PyBullet body for every trunk, branch, foliage clump, fruit and obstacle
# (building 2,000 takes 1.4 s) and renders them all in every camera frame; whole-world contact
# checks cost 1.2 ms in a generated world (~250 bodies) and 17 ms at 2,000 (2-core machine).
MAX_SHAPES = 2000
MAX_ID_LENGTH = 64
MAX_NAME_LENGTH = 200
MAX_SEED = 2**63 - 1
# Navigation's occupancy grid has a cell per 5 cm: 400 cells per square metre. 1,000 m^2 is about
# 0.41 M cells with the border, 1.6 MB of int32 labels and 3.3 MB of float64 clearance.
MAX_BOUNDS_SIDE_M = 100.0
MAX_BOUNDS_AREA_M2 = 1000.0
MAX_COORDINATE_M = 1000.0  # |x|, |y| of anything: the map origin is at the orchard
MAX_HEIGHT_M = 10.0  # z of any point, and the height of a trunk or an obstacle
TRUNK_RADIUS_M = (0.01, 0.5)
TRUNK_HEIGHT_M = (0.1, MAX_HEIGHT_M)
MAX_CANOPY_RADIUS_M = 5.0
MAX_BRANCH_RADIUS_M = 0.3
MAX_LEAF_RADIUS_M = 1.0
FRUIT_RADIUS_M = (0.005, 0.2)
MAX_YAW_RAD = 2 * math.pi
# The Husky's footprint at a nominal stop keeps navigation's default margin clear (a goal closer
# than that to an obstacle is refused); at the start the bare footprint must be clear.
STOP_CLEARANCE_M = FOOTPRINT_MARGIN_M


def _finite(low: float, high: float, *, gt: bool = False) -> Any:
    """A strict, finite float in [low, high] (or (low, high] with `gt`): "0.1" and true are not
    numbers."""
    if gt:
        return Field(strict=True, allow_inf_nan=False, gt=low, le=high)
    return Field(strict=True, allow_inf_nan=False, ge=low, le=high)


Coordinate = Annotated[float, _finite(-MAX_COORDINATE_M, MAX_COORDINATE_M)]
Height = Annotated[float, _finite(0.0, MAX_HEIGHT_M)]
Point3 = tuple[Coordinate, Coordinate, Height]
Point2 = tuple[Coordinate, Coordinate]


def _plain(text: str) -> str:
    if any(unicodedata.category(c) == "Cc" for c in text):
        raise ValueError("must not contain control characters (line breaks, tabs, ...)")
    return text


def _identifier(text: str) -> str:
    _plain(text)
    if "," in text:
        raise ValueError("must not contain a comma (`orchard run --trees` separates ids by one)")
    if text != text.strip():
        raise ValueError("must not begin or end with whitespace")
    return text


Id = Annotated[str, Field(min_length=1, max_length=MAX_ID_LENGTH), AfterValidator(_identifier)]
Name = Annotated[str, Field(max_length=MAX_NAME_LENGTH), AfterValidator(_plain)]


class Trunk(Strict):
    position: Point2
    radius: Annotated[float, _finite(*TRUNK_RADIUS_M)]
    height: Annotated[float, _finite(*TRUNK_HEIGHT_M)]

    def outline(self) -> Circle:
        """Its footprint on the ground."""
        return Circle(self.position[0], self.position[1], self.radius)


CanopyRadius = Annotated[float, _finite(0.0, MAX_CANOPY_RADIUS_M, gt=True)]


class Canopy(Strict):
    """An ellipsoid of foliage around the upper trunk."""

    center: Point3
    radii: tuple[CanopyRadius, CanopyRadius, CanopyRadius]


class Branch(Strict):
    start: Point3
    end: Point3
    radius: Annotated[float, _finite(0.0, MAX_BRANCH_RADIUS_M, gt=True)]


class Leaf(Strict):
    """A clump of foliage: a sphere the camera cannot see through and the arm can push aside."""

    center: Point3
    radius: Annotated[float, _finite(0.0, MAX_LEAF_RADIUS_M, gt=True)]


class Tree(Strict):
    id: Id
    trunk: Trunk
    canopy: Canopy
    branches: list[Branch] = Field(default=[], max_length=MAX_BRANCHES_PER_TREE)
    foliage: list[Leaf] = Field(default=[], max_length=MAX_LEAVES_PER_TREE)
    nominal_stop: Pose2D = Field(description="Where the Husky base_link stops to harvest this tree")

    @property
    def far_stop(self) -> Pose2D:
        """The nominal stop mirrored across the line along the row through the canopy's centre:
        the same gap to the canopy, facing it from the lane beyond the row."""
        stop, centre_y = self.nominal_stop, self.canopy.center[1]
        return Pose2D(x=stop.x, y=2 * centre_y - stop.y, yaw=wrap_angle(-stop.yaw))


class Fruit(Strict):
    id: Id
    tree_id: Id
    position: Point3
    radius: Annotated[float, _finite(*FRUIT_RADIUS_M)]
    branch: Annotated[int, Field(strict=True, ge=0)] | None = Field(
        default=None, description="The index in its tree's branches of the wood its spur grows "
        "on; None where the world's author did not say")
    stem: Point3 | None = Field(
        default=None, description="Where its stem meets the spur it hangs from (above the fruit): "
        "the point a fruit pulled off its place is judged from")


ObstacleSide = Annotated[float, _finite(0.0, MAX_BOUNDS_SIDE_M, gt=True)]
ObstacleHeight = Annotated[float, _finite(0.0, MAX_HEIGHT_M, gt=True)]


class Obstacle(Strict):
    """A box on the ground (posts, the row's edges): navigation keeps the footprint clear of it."""

    id: Id
    kind: Id = "box"
    center: Point3
    size: tuple[ObstacleSide, ObstacleSide, ObstacleHeight]
    yaw: Annotated[float, _finite(-MAX_YAW_RAD, MAX_YAW_RAD)] = 0.0

    def outline(self) -> Box:
        """Its footprint on the ground."""
        return Box.at(self.center[0], self.center[1], self.yaw, self.size[0] / 2,
                      self.size[1] / 2)


class Bounds(Strict):
    x_min: Coordinate
    x_max: Coordinate
    y_min: Coordinate
    y_max: Coordinate

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if self.x_min >= self.x_max or self.y_min >= self.y_max:
            raise ValueError("bounds must have x_min < x_max and y_min < y_max")
        width, depth = self.x_max - self.x_min, self.y_max - self.y_min
        if max(width, depth) > MAX_BOUNDS_SIDE_M:
            raise ValueError(f"bounds are {width:.1f} m x {depth:.1f} m: at most "
                             f"{MAX_BOUNDS_SIDE_M:g} m along each axis")
        if width * depth > MAX_BOUNDS_AREA_M2:
            raise ValueError(f"bounds cover {width * depth:.0f} m^2: at most "
                             f"{MAX_BOUNDS_AREA_M2:g} m^2 (navigation's 5 cm grid)")
        return self

    def contains(self, x: float, y: float) -> bool:
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max


class World(Strict):
    format: str = Field(default=WORLD_FORMAT, max_length=32)
    name: Name
    seed: int = Field(strict=True, ge=0, le=MAX_SEED)
    bounds: Bounds
    robot_start: Pose2D
    trees: list[Tree] = Field(min_length=1, max_length=MAX_TREES)
    fruits: list[Fruit] = Field(default=[], max_length=MAX_FRUITS)
    obstacles: list[Obstacle] = Field(default=[], max_length=MAX_OBSTACLES)

    @model_validator(mode="after")
    def _consistent(self) -> Self:
        if self.format != WORLD_FORMAT:
            raise ValueError(f"format must be {WORLD_FORMAT!r}, got {self.format!r}")
        shapes = self.shape_count()
        if shapes > MAX_SHAPES:
            raise ValueError(f"{shapes} shapes (trunks, branches, foliage, fruits and obstacles): "
                             f"at most {MAX_SHAPES}, what the simulator can run")
        _unique("trees", [t.id for t in self.trees])
        _unique("fruits", [f.id for f in self.fruits])
        _unique("obstacles", [o.id for o in self.obstacles])
        branch_counts = {t.id: len(t.branches) for t in self.trees}
        for i, fruit in enumerate(self.fruits):
            if fruit.tree_id not in branch_counts:
                raise ValueError(f"fruits.{i}.tree_id: unknown tree {fruit.tree_id!r}")
            branches = branch_counts[fruit.tree_id]
            if fruit.branch is not None and fruit.branch >= branches:
                raise ValueError(f"fruits.{i}.branch: {fruit.branch}, but tree "
                                 f"{fruit.tree_id!r} has {branches} branches")
        for i, tree in enumerate(self.trees):
            if not self.bounds.contains(*tree.trunk.position):
                raise ValueError(f"trees.{i}.trunk.position: {_xy(tree.trunk.position)} lies "
                                 "outside bounds")
        for label, pose, clearance in self._named_poses():
            _check_pose(label, pose)
            if not self.bounds.contains(pose.x, pose.y):
                raise ValueError(f"{label}: ({pose.x:.2f}, {pose.y:.2f}) lies outside bounds")
            problem = self._footprint_problem(pose, clearance)
            if problem:
                raise ValueError(f"{label}: the Husky's footprint at ({pose.x:.2f}, "
                                 f"{pose.y:.2f}){_with(clearance)} {problem}")
        return self

    def _named_poses(self) -> list[tuple[str, Pose2D, float]]:
        poses = [("robot_start", self.robot_start, 0.0)]
        poses += [(f"trees.{i}.nominal_stop", t.nominal_stop, STOP_CLEARANCE_M)
                  for i, t in enumerate(self.trees)]
        return poses

    def _footprint_problem(self, pose: Pose2D, clearance: float) -> str | None:
        """What the footprint at `pose`, grown by `clearance`, overlaps or crosses; None: clear."""
        box = Box.at(pose.x, pose.y, pose.yaw, FOOTPRINT_LENGTH / 2 + clearance,
                     FOOTPRINT_WIDTH / 2 + clearance)
        b = self.bounds
        if any(not b.contains(x, y) for x, y in box.corners()):
            return "reaches outside bounds"
        for tree in self.trees:
            if box.meets(tree.trunk.outline()):
                return f"overlaps the trunk of tree {tree.id!r}"
        for obstacle in self.obstacles:
            if box.meets(obstacle.outline()):
                return f"overlaps obstacle {obstacle.id!r}"
        return None

    def tree(self, tree_id: str) -> Tree:
        return next(t for t in self.trees if t.id == tree_id)

    def shape_count(self) -> int:
        """The bodies the simulator builds for this world (besides the ground and the robot)."""
        return (sum(1 + len(t.branches) + len(t.foliage) for t in self.trees) + len(self.fruits)
                + len(self.obstacles))


def _check_pose(label: str, pose: Pose2D) -> None:
    if abs(pose.yaw) > MAX_YAW_RAD:
        raise ValueError(f"{label}.yaw: {pose.yaw:.3g} rad, at most 2 pi either way")


def _with(clearance: float) -> str:
    return f" with {clearance:.2f} m clearance" if clearance else ""


def _xy(point: tuple[float, float]) -> str:
    return f"({point[0]:.2f}, {point[1]:.2f})"


def _unique(field: str, ids: list[str]) -> None:
    seen: set[str] = set()
    for i, item in enumerate(ids):
        if item in seen:
            raise ValueError(f"{field}.{i}.id: duplicate id {item!r}")
        seen.add(item)


class WorldFileError(ValueError):
    """A world file that cannot be used, with a message that names what is wrong."""


def load_world(path: str | Path) -> World:
    path = Path(path)
    text = read_text_file(path, MAX_WORLD_FILE_BYTES, "world file", WorldFileError)
    return parse_world(text, source=str(path))


def parse_world(text: str, source: str = "world") -> World:
    try:
        return World.model_validate_json(text, strict=True)
    except ValidationError as exc:
        raise WorldFileError(f"{source}: invalid world file\n{describe_errors(exc)}") from exc


MAX_ERRORS_SHOWN = 20
MAX_MESSAGE_CHARS = 300  # of each problem's message: one may quote the whole bad input


def describe_errors(exc: ValidationError, limit: int = MAX_ERRORS_SHOWN) -> str:
    """One line per problem, each naming the field by its dotted path; at most `limit` lines and
    a count of the rest, so a huge bad input does not make a huge message."""
    errors = exc.errors(include_url=False, include_input=False)
    lines = []
    for err in errors[:limit]:
        where = ".".join(str(p) for p in err["loc"]) or "(root)"
        lines.append(f"  {where}: {shorten(err['msg'], MAX_MESSAGE_CHARS)}")
    if len(errors) > limit:
        lines.append(f"  ... and {len(errors) - limit} more")
    return "\n".join(lines)
