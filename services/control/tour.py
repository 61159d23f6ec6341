"""The tour: which stops, in which order, and how close the robot came to each."""

from __future__ import annotations

import math
from dataclasses import dataclass

from schemas.geometry import Pose2D, wrap_angle
from schemas.world import World


@dataclass(frozen=True)
class Stop:
    tree_id: str
    target: Pose2D


def plan_tour(world: World, tree_ids: list[str] | None = None) -> list[Stop]:
    """The nominal stop of each tree, in the order asked (default: the world's order)."""
    known = {t.id: t for t in world.trees}
    order = tree_ids if tree_ids is not None else list(known)
    if not order:
        raise ValueError("no trees to visit: name at least one tree, or none for every tree")
    unknown = [t for t in order if t not in known]
    if unknown:
        raise ValueError(f"unknown tree ids: {quote_some(unknown)}")
    return [Stop(tree_id, known[tree_id].nominal_stop) for tree_id in order]


def quote_some(items: list[str], limit: int = 5, width: int = 64) -> str:
    """The first `limit` items (each cut to `width` characters) and how many more: an error
    never echoes a huge request back."""
    shown = [item if len(item) <= width else item[:width] + "..." for item in items[:limit]]
    more = f" and {len(items) - limit} more" if len(items) > limit else ""
    return ", ".join(shown) + more


def stop_errors(pose: Pose2D, target: Pose2D) -> tuple[float, float]:
    """Position error (m) and absolute yaw error (degrees) of `pose` against `target`."""
    position = math.hypot(pose.x - target.x, pose.y - target.y)
    return position, abs(math.degrees(wrap_angle(pose.yaw - target.yaw)))
