"""The harvest service's station queryables: stations for grasps (`harvest/stations`: inverse
reachability, then the pick's own IK for what the map has no pose for) and view stations for
what perception's canopy record has not seen (`harvest/view_stations`)."""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from fabric.node import Node, Rejected, RequestError
from schemas.canopy import CanopyDecodeError, CanopyQuery, CanopyReport
from schemas.failure import FailureCode
from schemas.geometry import Pose2D
from schemas.harvest import (
    Station,
    StationPlan,
    StationRequest,
    ViewStation,
    ViewStationPlan,
    ViewStationRequest,
)
from schemas.world import World
from services.harvest.config import HarvestConfig
from services.harvest.pick.station_check import station_grasp_check
from services.harvest.placement.fruits_and_stations import FruitTarget
from services.harvest.placement.ik_search import search_station
from services.harvest.placement.planner import PlanningMaps, WorldContext, plan_bases
from services.harvest.robot_state import RobotState
from services.harvest.views.gain import Record
from services.harvest.views.stations import (
    candidate_poses,
    plan_view_stations,
    view_cameras_in_base,
)

log = logging.getLogger(__name__)


class StationPlanner:
    """Answers both station queryables from the surveyed world, the maps and the robot's pose;
    `shoulder` and `radius` are the workspace sphere (link0 frame)."""

    def __init__(self, node: Node, config: HarvestConfig, world: World, maps: PlanningMaps,
                 robot: RobotState, shoulder: np.ndarray, radius: float) -> None:
        self._node, self._config, self._world, self._maps = node, config, world, maps
        self._robot, self._shoulder, self._radius = robot, shoulder, radius
        self._context = WorldContext.build(world, maps)
        self.cameras = view_cameras_in_base(config.look_joints)
        self._queryables = [
            node.serve(node.keys.stations, StationRequest, self.on_stations),
            node.serve(node.keys.view_stations, ViewStationRequest, self.on_view_stations)]

    def on_stations(self, request: StationRequest) -> StationPlan:
        began = time.perf_counter()
        base = self._robot.base()
        start = (base.x, base.y) if base is not None else None
        fruits = [FruitTarget(f.id, (f.position_map.x, f.position_map.y, f.position_map.z))
                  for f in request.fruits]
        check = station_grasp_check(self._world.trees, self._world.obstacles)
        plan = plan_bases(fruits, self._world, self._maps, start=start, context=self._context,
                          facing=request.facing_yaw, grasp_check=check)

        def grasp(base: tuple[float, float, float], fruit: np.ndarray) -> bool:
            # the workspace sphere first: a scene for the pick's IK costs 20-60 ms
            local = self._maps.mount.fruit_in_arm(*(np.array([v]) for v in base), fruit[None])
            return (float(np.linalg.norm(local[0] - self._shoulder)) <= self._radius
                    and check(base, fruit))

        served = {s.base: list(s.fruit_ids) for s in plan.stations}
        unreachable = []
        for u in plan.unreachable:  # what the map has no pose for, by the pick's own IK
            fruit = np.array(next(f.position for f in fruits if f.id == u["id"]))
            found = search_station(fruit, self._sides(fruit, start, request.facing_yaw),
                                   self._maps.mount.xy, self._context.footprint.exact, grasp,
                                   self._config.ik_search, list(served))
            if found is None:
                unreachable.append(u["id"])
            else:
                served.setdefault(found, []).append(u["id"])
        stations = [Station(pose=Pose2D(x=b[0], y=b[1], yaw=b[2]), fruit_ids=ids)
                    for b, ids in served.items()]
        log.info("stations for %d fruits: %d stations, %d by the pick's IK search, %d "
                 "unreachable, in %.2f s", len(fruits), len(stations),
                 len(plan.unreachable) - len(unreachable), len(unreachable),
                 time.perf_counter() - began)
        return StationPlan(header=self._node.header(self._node.keys.stations), stations=stations,
                           unreachable=unreachable)

    def _sides(self, fruit: np.ndarray, start: tuple[float, float] | None,
               facing: float | None) -> list[float]:
        """The yaws facing the row a station may have, the robot's side of the fruit first."""
        sides = [float(y) for y in self._context.sides
                 if facing is None or math.cos(y - facing) > 0]
        if start is None:
            return sides
        towards = np.array(start) - fruit[:2]
        # a base on the robot's side faces the fruit away from the robot
        return sorted(sides, key=lambda y: towards @ np.array([math.cos(y), math.sin(y)]))

    def on_view_stations(self, request: ViewStationRequest) -> ViewStationPlan:
        tree = next((t for t in self._world.trees if t.id == request.tree_id), None)
        if tree is None:
            raise Rejected(f"no surveyed tree {request.tree_id!r}", FailureCode.BAD_REQUEST)
        record = self.canopy(tree.id)
        clear = [p for p in candidate_poses(tree, self._config.views.offsets_m)
                 if self._context.footprint.exact(p.x, p.y, p.yaw)
                 and (request.exclude_lane_of is None
                      or math.cos(p.yaw - request.exclude_lane_of) <= 0)]
        planned = plan_view_stations(record, clear, self.cameras, self._config.views.lens(),
                                     self._config.views.planning())
        return ViewStationPlan(
            header=self._node.header(self._node.keys.view_stations),
            stations=[ViewStation(pose=p.pose, views=p.views, gain_voxels=round(p.gain, 1))
                      for p in planned], unseen_voxels=len(record.targets))

    def canopy(self, tree_id: str) -> Record:
        """Perception's record of the tree's canopy."""
        try:
            report = self._node.request(self._node.keys.canopy, CanopyQuery(tree_id=tree_id),
                                        CanopyReport, timeout=self._config.request_timeout_s)
            return Record.of(report.trees[0])
        except (RequestError, CanopyDecodeError, IndexError) as exc:
            raise Rejected(f"no canopy record of {tree_id}: {exc}", FailureCode.NO_REPLY) from exc
