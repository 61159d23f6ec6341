"""The world file: an orchard row the simulator builds and the planners read.

Positions are in the `map` frame (metres, z up, ground at z = 0). Fruits are ground truth: only the
simulator and the evaluation tools read them; no planning service may.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Self

from pydantic import Field, ValidationError, model_validator

from schemas.base import Strict
from schemas.geometry import Pose2D

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Point3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
Point2 = tuple[FiniteFloat, FiniteFloat]
Size3 = tuple[PositiveFloat, PositiveFloat, PositiveFloat]

WORLD_FORMAT = "orchard-world/1"


class Trunk(Strict):
    position: Point2
    radius: PositiveFloat
    height: PositiveFloat


class Canopy(Strict):
    """An ellipsoid of foliage around the upper trunk."""

    center: Point3
    radii: Size3


class Branch(Strict):
    start: Point3
    end: Point3
    radius: PositiveFloat


class Leaf(Strict):
    """A clump of foliage: a sphere the camera cannot see through and the arm can push aside."""

    center: Point3
    radius: PositiveFloat


class Tree(Strict):
    id: str = Field(min_length=1)
    trunk: Trunk
    canopy: Canopy
    branches: list[Branch] = []
    foliage: list[Leaf] = []
    nominal_stop: Pose2D = Field(description="Where the Husky base_link stops to harvest this tree")


class Fruit(Strict):
    id: str = Field(min_length=1)
    tree_id: str
    position: Point3
    radius: PositiveFloat
    placement: Literal["front", "behind", "high", "deep"] | None = Field(
        default=None, description="How the generator placed it, for evaluation by category")


class Obstacle(Strict):
    """A box on the ground (posts, the row's edges): navigation keeps the footprint clear of it."""

    id: str = Field(min_length=1)
    kind: str = "box"
    center: Point3
    size: Size3
    yaw: FiniteFloat = 0.0


class Bounds(Strict):
    x_min: FiniteFloat
    x_max: FiniteFloat
    y_min: FiniteFloat
    y_max: FiniteFloat

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if self.x_min >= self.x_max or self.y_min >= self.y_max:
            raise ValueError("bounds must have x_min < x_max and y_min < y_max")
        return self

    def contains(self, x: float, y: float) -> bool:
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max


class World(Strict):
    format: str = WORLD_FORMAT
    name: str
    seed: int
    bounds: Bounds
    robot_start: Pose2D
    trees: list[Tree] = Field(min_length=1)
    fruits: list[Fruit] = []
    obstacles: list[Obstacle] = []

    @model_validator(mode="after")
    def _consistent(self) -> Self:
        if self.format != WORLD_FORMAT:
            raise ValueError(f"format must be {WORLD_FORMAT!r}, got {self.format!r}")
        _unique("trees", [t.id for t in self.trees])
        _unique("fruits", [f.id for f in self.fruits])
        _unique("obstacles", [o.id for o in self.obstacles])
        tree_ids = {t.id for t in self.trees}
        for i, fruit in enumerate(self.fruits):
            if fruit.tree_id not in tree_ids:
                raise ValueError(f"fruits.{i}.tree_id: unknown tree {fruit.tree_id!r}")
        for label, pose in self._named_poses():
            if not self.bounds.contains(pose.x, pose.y):
                raise ValueError(f"{label}: ({pose.x:.2f}, {pose.y:.2f}) lies outside bounds")
        return self

    def _named_poses(self) -> list[tuple[str, Pose2D]]:
        poses = [("robot_start", self.robot_start)]
        poses += [(f"trees.{i}.nominal_stop", t.nominal_stop) for i, t in enumerate(self.trees)]
        return poses

    def tree(self, tree_id: str) -> Tree:
        return next(t for t in self.trees if t.id == tree_id)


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
    try:
        text = path.read_text()
    except OSError as exc:
        raise WorldFileError(f"{path}: cannot read ({exc.strerror})") from exc
    return parse_world(text, source=str(path))


def parse_world(text: str | bytes, source: str = "world") -> World:
    try:
        return World.model_validate_json(text)
    except ValidationError as exc:
        raise WorldFileError(f"{source}: invalid world file\n{describe_errors(exc)}") from exc


def describe_errors(exc: ValidationError) -> str:
    """One line per problem, each naming the field by its dotted path."""
    lines = []
    for err in exc.errors():
        where = ".".join(str(p) for p in err["loc"]) or "(root)"
        lines.append(f"  {where}: {err['msg']}")
    return "\n".join(lines)
