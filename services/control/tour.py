"""The tour: which stops, in which order, and how close the robot came to each.

Each tree is seen first from its nominal stop in the lane; with both sides asked, the robot then
comes round the row's end and stops at each tree again from the far lane, in reverse order (no
drive back), facing it from its mirror image across the canopy's centre line: what hangs behind
the trunk, invisible from the lane, faces the camera there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from schemas.geometry import Pose2D, wrap_angle
from schemas.text import shorten
from schemas.world import World

Side = Literal["lane", "far"]


@dataclass(frozen=True)
class Stop:
    tree_id: str
    target: Pose2D
    side: Side = "lane"


def plan_tour(world: World, tree_ids: list[str] | None = None,
              sides: Literal["lane", "both"] = "lane") -> list[Stop]:
    """The nominal stop of each tree, in the order asked (default: the world's order); with
    both sides, then each tree's far stop in reverse order."""
    known = {t.id: t for t in world.trees}
    order = tree_ids if tree_ids is not None else list(known)
    if not order:
        raise ValueError("no trees to visit: name at least one tree, or none for every tree")
    unknown = [t for t in order if t not in known]
    if unknown:
        raise ValueError(f"unknown tree ids: {quote_some(unknown)}")
    lane = [Stop(tree_id, known[tree_id].nominal_stop) for tree_id in order]
    if sides == "lane":
        return lane
    return lane + [Stop(tree_id, known[tree_id].far_stop, "far") for tree_id in reversed(order)]


def quote_some(items: list[str], limit: int = 5, width: int = 64) -> str:
    """The first `limit` items (each cut to `width` characters) and how many more: an error
    never echoes a huge request back."""
    shown = [shorten(item, width) for item in items[:limit]]
    more = f" and {len(items) - limit} more" if len(items) > limit else ""
    return ", ".join(shown) + more


def stop_errors(pose: Pose2D, target: Pose2D) -> tuple[float, float]:
    """Position error (m) and absolute yaw error (degrees) of `pose` against `target`."""
    position = math.hypot(pose.x - target.x, pose.y - target.y)
    return position, abs(math.degrees(wrap_angle(pose.yaw - target.yaw)))
