"""View stations: base poses whose views reveal the most of a tree's unseen canopy.

A camera pose is the base pose composed with one of the service's look poses (tcp by the URDF's
kinematics, then the camera's mount): so the base poses that put a look pose's camera where it
should be are the inverse of that composition, and the planner searches them directly. The
candidates are each of the tree's two stops (the lane's and the far lane's) slid along the row by
`offsets_m`, at the stop's yaw, kept where the footprint is clear in navigation's grid; each is
scored by the greedy choice of its views (gain.choose_views), and stations are taken greedily
while the next reveals at least `min_station_gain` voxels the chosen ones would not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from description.kinematics import base_in_map, nominal_camera_in_tcp, tcp_in_base
from schemas.geometry import Pose2D
from schemas.world import Tree
from services.harvest.views.gain import Lens, Record, choose_views, visibility


@dataclass(frozen=True)
class ViewPlanning:
    unseen_opacity: float = 0.5
    min_view_gain: float = 15.0  # voxels
    min_station_gain: float = 60.0  # voxels
    views_per_station: int = 4
    max_stations: int = 1
    offsets_m: tuple[float, ...] = (-0.6, -0.3, 0.0, 0.3, 0.6)


@dataclass(frozen=True)
class PlannedView:
    pose: Pose2D
    views: list[int]
    gain: float


def candidate_poses(tree: Tree, offsets_m: tuple[float, ...]) -> list[Pose2D]:
    """Each stop of the tree slid along the row (perpendicular to the stop's heading)."""
    poses = []
    for stop in (tree.nominal_stop, tree.far_stop):
        along = (math.cos(stop.yaw - math.pi / 2), math.sin(stop.yaw - math.pi / 2))
        poses += [Pose2D(x=stop.x + d * along[0], y=stop.y + d * along[1], yaw=stop.yaw)
                  for d in offsets_m]
    return poses


def cameras_at(base: Pose2D, cameras_in_base: np.ndarray) -> np.ndarray:
    """(V, 4, 4) the look poses' cameras in map from `base`."""
    return base_in_map(base)[None] @ cameras_in_base


def plan_view_stations(record: Record, candidates: list[Pose2D], cameras_in_base: np.ndarray,
                       lens: Lens, planning: ViewPlanning) -> list[PlannedView]:
    """The best stations of `candidates` (already checked clear), best first."""
    if not len(record.targets) or not candidates:
        return []
    seen = np.array([[visibility(record, camera, lens, planning.unseen_opacity)
                      for camera in cameras_at(pose, cameras_in_base)] for pose in candidates])
    already = np.zeros(len(record.targets))
    chosen: list[PlannedView] = []
    while len(chosen) < planning.max_stations:
        best: PlannedView | None = None
        for pose, views_seen in zip(candidates, seen, strict=True):
            views, gains = choose_views(views_seen, already, planning.min_view_gain,
                                        planning.views_per_station)
            if views and (best is None or sum(gains) > best.gain):
                best = PlannedView(pose, views, sum(gains))
        if best is None or best.gain < planning.min_station_gain:
            break
        chosen.append(best)
        index = candidates.index(best.pose)
        already = 1.0 - (1.0 - already) * np.prod(1.0 - seen[index][best.views], axis=0)
    return chosen


def view_cameras_in_base(look_joints: tuple) -> np.ndarray:
    """(V, 4, 4) each look pose's camera (optical frame) in base_link, by the URDF's mount."""
    mount = nominal_camera_in_tcp()
    return np.array([tcp_in_base(np.array(joints)) @ mount for joints in look_joints])


def next_best_views(record: Record, base: Pose2D, cameras_in_base: np.ndarray,
                    candidates: list[int], lens: Lens, planning: ViewPlanning) -> list[int]:
    """Of the look poses `candidates` (indices), those worth taking from `base` given what the
    record has seen, best first: each adds at least `min_view_gain` expected voxels."""
    if not candidates or not len(record.targets):
        return []
    cameras = cameras_at(base, cameras_in_base[candidates])
    seen = np.array([visibility(record, c, lens, planning.unseen_opacity) for c in cameras])
    chosen, _ = choose_views(seen, None, planning.min_view_gain, len(candidates))
    return [candidates[i] for i in chosen]
