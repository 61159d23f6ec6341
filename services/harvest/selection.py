"""Which perceived fruits a system attempts from where the base stands (section 5.4).

- basic: every fruit inside the arm's workspace boundary, a sphere about the shoulder;
- rm and irm: only fruits whose composite reachability score (CRS, weights HI:RI:MI 5:3:2 in the
  map, or any others over its stored indices) clears the percentile threshold (40th by default),
  the paper's best (`reach/criterion.py`: the experiments ask the same); and, unless the
  decision is the map's alone (`decision = "map"`, what Tables 1 and 2 evaluate), only those the
  pick's own IK finds a collision-free grasp for among the surveyed trunks, branches, posts and
  crates, which the map's model of the arm does not know.

Fruits are attempted nearest the camera first (section 3.3). At a station planned for known
fruits, the views perceived from are those that look nearest them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from schemas.geometry import Pose2D
from schemas.harvest import SkipReason
from services.harvest.arm.kinematics import arm_kinematics
from services.harvest.pick.scene import map_to_arm_base
from services.harvest.reach.criterion import MapCriterion
from services.harvest.reach.map_file import ReachabilityMap


@dataclass(frozen=True)
class Candidate:
    fruit_id: str
    position_link0: np.ndarray
    crs: float
    hi: float
    ri: float
    mi: float
    attempt: bool
    reason: str = ""  # why not, when not attempted
    skip: SkipReason | None = None  # the same, for programs (control plans stations for it)


def workspace_radius(rmap: ReachabilityMap, shoulder: np.ndarray) -> float:
    """How far from the shoulder the map's reachable voxels reach: the workspace boundary."""
    centres = rmap.voxel_centers[rmap.ri > 0]
    return float(np.max(np.linalg.norm(centres - shoulder, axis=1))) if len(centres) else 0.0


def select(system: str, ids: list[str], link0_points: np.ndarray, camera_link0: np.ndarray,
           rmap: ReachabilityMap, shoulder: np.ndarray, radius_m: float,
           criterion: MapCriterion,
           grasp_check: Callable[[str, np.ndarray], bool] | None = None,
           fallen: np.ndarray | None = None) -> list[Candidate]:
    """Every fruit with its scores and whether `system` attempts it, nearest the camera first.
    `grasp_check(fruit id, link0 point)`: rm's and irm's further test of a fruit the map
    passed;
    `fallen`: which fruits lie on the ground, attempted by no system."""
    points = np.atleast_2d(np.asarray(link0_points, float)).reshape(-1, 3)
    scores = rmap.query(points) if len(points) else {
        name: np.zeros(0) for name in ("crs", "hi", "ri", "mi")}
    threshold = criterion.threshold(rmap)
    harvestable, score = criterion.passes(scores, threshold), criterion.scores(scores)
    order = np.argsort(np.linalg.norm(points - camera_link0, axis=1), kind="stable")
    out = []
    for i in order:
        indices = {name: float(scores[name][i]) for name in ("crs", "hi", "ri", "mi")}
        distance = float(np.linalg.norm(points[i] - shoulder))
        if fallen is not None and fallen[i]:
            attempt, skip = False, SkipReason.FALLEN
            why = "on the ground: fallen fruit is not harvested"
        elif system == "basic":
            attempt, skip = distance <= radius_m, SkipReason.OUTSIDE_WORKSPACE
            why = "" if attempt else (f"outside the workspace ({distance:.2f} m from the "
                                      f"shoulder, boundary {radius_m:.2f} m)")
        else:
            attempt, skip = bool(harvestable[i]), SkipReason.BELOW_THRESHOLD
            why = "" if attempt else (f"score {score[i]:.3f} below {criterion.describe()} "
                                      f"({threshold:.3f})")
            if attempt and grasp_check is not None and not grasp_check(ids[i], points[i]):
                attempt, skip = False, SkipReason.NO_GRASP
                why = "no collision-free grasp from here among the surveyed trees"
        out.append(Candidate(ids[i], points[i], **indices, attempt=attempt, reason=why,
                             skip=None if attempt else skip))
    return out


def views_towards(views: tuple, target_link0: np.ndarray, count: int) -> tuple:
    """The `count` look poses (joints) whose camera points nearest `target_link0`, best first:
    the eye-in-hand camera looks along the tcp's approach axis (z)."""
    tcp, rotation = arm_kinematics().tool_pose(np.array(views, float))
    towards = np.asarray(target_link0, float) - tcp
    cosine = np.einsum("ij,ij->i", rotation[:, :, 2], towards) / np.linalg.norm(towards, axis=1)
    return tuple(views[i] for i in np.argsort(-cosine, kind="stable")[:count])


def station_views(views: tuple, fruit_ids: list[str], known_map: dict[str, np.ndarray],
                  base: Pose2D, count: int) -> tuple:
    """At a station planned for `fruit_ids`: the `count` views that look nearest the middle of
    those last perceived (`known_map`, in map) from a base at `base`, best first; all `views`,
    in order, when none of them was."""
    known = [known_map[i] for i in fruit_ids if i in known_map]
    if not known:
        return views
    target = map_to_arm_base(np.mean(known, axis=0)[None], base)[0]
    return views_towards(views, target, count)
