"""The harvest service: the harvest action (pick the perceived fruits from where the base stands)
and the station planners (stations.py: base poses for fruits out of reach, and for views of what
is unseen).

It sees what a robot has: perception's fruits, joint states, the base's pose estimate and clock,
the gripper's contact (holding or not) and the surveyed orchard; never the fruits' truth.
Mission time counts what the robot spends: the arm's simulated motion, the fixed capture and
gripper costs, and the wall time of its own planning.
"""

from __future__ import annotations

import logging
import time

import numpy as np

import description
from fabric.action import Aborted, ActionClient, ActionServer, ServerGoal
from fabric.node import Node, Rejected, RequestError
from schemas.base import Time
from schemas.failure import FailureCode
from schemas.geometry import Pose2D
from schemas.harvest import (
    FruitOutcome,
    HarvestFeedback,
    HarvestGoal,
    HarvestResult,
    SkipReason,
)
from schemas.perception import FruitList, FruitQuery, PerceivedFruit, SceneUpdate
from schemas.sim import (
    ArmTrajectoryFeedback,
    ArmTrajectoryGoal,
    ArmTrajectoryResult,
    BaseState,
    JointState,
)
from schemas.world import load_world
from services.harvest import markers
from services.harvest.arm.kinematics import arm_kinematics
from services.harvest.config import HarvestConfig
from services.harvest.fabric_arm import FabricArm
from services.harvest.fabric_eye import FabricEye
from services.harvest.goal_run import GoalRun
from services.harvest.mission_clock import MissionClock
from services.harvest.pick.crop import CropScenes
from services.harvest.pick.grasp_pose import solve_grasp
from services.harvest.pick.motion import MotionPlanningError, MotionSettings
from services.harvest.pick.scene import (
    PlanningScene,
    fruit_obstacles,
    map_to_arm_base,
    world_obstacles,
)
from services.harvest.pick.sequence import ArmFailed, Canceled, Picker
from services.harvest.placement.config import BasePlanConfig
from services.harvest.placement.planner import PlanningMaps
from services.harvest.robot_state import RobotState
from services.harvest.selection import Candidate, select, station_views, workspace_radius
from services.harvest.stations import StationPlanner
from services.harvest.views.stations import (
    next_best_views,
)

log = logging.getLogger(__name__)
SHOULDER_IN_LINK0 = np.array([0.0, 0.0, description.SHOULDER_HEIGHT_IN_LINK0])
# Solvers first needed at a tree, not at start (1.5 s of imports; the harvest is the fleet's last
# to be ready without them): their modules import them where used, and these load once it serves
PRELOAD = ("toppra", "toppra.algorithm", "toppra.constraint", "sklearn.cluster")
# wall seconds a goal waits for the base state its stop was reached on (unpaced, one that lags
# by a few ms is decimetres or degrees behind: the picks would aim beside the fruits)
SETTLED_WAIT_S = 2.0


class HarvestService:
    def __init__(self, node: Node, config: HarvestConfig) -> None:
        self._node, self._config = node, config
        self._world = load_world(config.world)
        self._maps = PlanningMaps.load(config.map_path, BasePlanConfig(
            footprint_margin_m=config.station_margin_m))
        self._radius = workspace_radius(self._maps.rmap, SHOULDER_IN_LINK0)
        self._robot = RobotState()
        self._tried: set[str] = set()  # fruit ids attempted at this tree: never twice
        self._known: dict[str, np.ndarray] = {}  # the last perceived fruits, in map
        self._subscriptions = [
            node.subscribe(node.keys.joint_states, JointState, self._robot.on_joints),
            node.subscribe(node.keys.base_state, BaseState, self._robot.on_base)]
        self._arm = ActionClient(node, node.keys.arm, ArmTrajectoryGoal, ArmTrajectoryFeedback,
                                 ArmTrajectoryResult)
        self._stations = StationPlanner(node, config, self._world, self._maps, self._robot,
                                        SHOULDER_IN_LINK0, self._radius)
        self._harvest = ActionServer(node, node.keys.harvest, HarvestGoal, HarvestFeedback,
                                     HarvestResult, self._execute, validate=self._validate)

    def run(self) -> None:
        self._node.announce()
        criterion = self._config.criterion
        log.info("harvest ready: workspace radius %.2f m, rm attempts %s (%.3f)",
                 self._radius, criterion.describe(), criterion.threshold(self._maps.rmap))
        self._node.shutdown.wait()

    def _validate(self, goal: HarvestGoal) -> str | None:
        if goal.tree_id not in {t.id for t in self._world.trees}:
            return f"no tree {goal.tree_id!r} in the surveyed world"
        views = len(self._config.look_joints)
        if goal.views is not None and not all(0 <= v < views for v in goal.views):
            return f"views are indices of the service's {views} views: 0 to {views - 1}"
        ready = self._robot.joints() is not None and self._robot.base() is not None
        return None if ready else "no joint or base state from the simulator yet"

    # --- harvesting
    def _settled_base(self, after_sim_s: float | None) -> Pose2D:
        if after_sim_s is None:
            base = self._robot.base()
        else:
            base, fresh = self._robot.base_after(after_sim_s, SETTLED_WAIT_S)
            if not fresh:
                log.warning("no base state from sim time %.2f s within %g s: harvesting from "
                            "the latest", after_sim_s, SETTLED_WAIT_S)
        assert base is not None  # the goal was accepted only once a base state had come
        return base

    def _execute(self, goal: ServerGoal[HarvestGoal, HarvestFeedback]) -> HarvestResult:
        spent = MissionClock(self._config)
        base = self._settled_base(goal.goal.base_after_sim_s)
        arm = FabricArm(self._node, self._arm, self._robot, self._config, goal.cancel_requested)
        fixed = world_obstacles(self._world.trees, self._world.obstacles, base)
        goal.publish_feedback(HarvestFeedback(phase="perceive", recognised=0, harvested=0,
                                              remaining=0))
        try:
            fruits = self._perceive(goal.goal, base, self._picker(PlanningScene(fixed)), arm,
                                    spent)
        except Canceled:
            return spent.result([])
        points = np.array([[f.position_map.x, f.position_map.y, f.position_map.z]
                           for f in fruits]).reshape(-1, 3)
        crop = CropScenes(fixed, fruit_obstacles([f.id for f in fruits], points,
                                                 [f.radius_m for f in fruits], base))
        candidates = self._choose(goal.goal, [f.id for f in fruits], points, base, arm, crop)
        run = GoalRun(goal, {f.id: f.position_map for f in fruits}, len(candidates))
        for candidate in candidates:
            outcome = self._attempt(run, candidate, self._picker(crop.picking(candidate.fruit_id)),
                                    arm, spent)
            if outcome.outcome == "harvested":
                crop.harvested(candidate.fruit_id)
            run.outcomes.append(outcome)
        self._stow(self._picker(crop.hanging()), arm, spent)
        run.feedback("done", None)
        return spent.result(run.outcomes)

    def _perceive(self, goal: HarvestGoal, base: Pose2D, picker: Picker, arm: FabricArm,
                  spent: MissionClock) -> list[PerceivedFruit]:
        """Look from the goal's views and return the fruits perception fused (the goal's own,
        at a station planned for some). Raises Canceled."""
        wanted, looks = goal.fruit_ids, self._config.look_joints
        adaptive = goal.views is None and wanted is None and self._config.views.adaptive
        if goal.views is not None:
            views = tuple(looks[i] for i in goal.views)
        elif adaptive:
            views = tuple(looks[i] for i in self._config.views.first_views)
        else:
            views = looks if wanted is None else station_views(
                looks, wanted, self._known, base, self._config.station_views)
        afresh = goal.new_tree or goal.retry
        if afresh:
            self._tried.clear()
        self._empty_gripper(picker, arm, spent)
        captured = self._look_from(views, afresh, spent, picker, arm)
        if adaptive:
            more = self._next_best_views(goal.tree_id, base, spent)
            captured += self._look_from(more, afresh and not captured, spent, picker, arm)
        return [f for f in self._fused(captured).fruits if wanted is None or f.id in wanted]

    def _choose(self, goal: HarvestGoal, ids: list[str], points: np.ndarray, base: Pose2D,
                arm: FabricArm, crop: CropScenes) -> list[Candidate]:
        """Which of the fruits (centres in `map`) the goal's system attempts, in order."""
        tcp, _ = arm_kinematics().tool_pose(arm.joints()[None])  # the camera rides beside it
        # at a station planned for them, its fruits are attempted as far as the arm reaches:
        # the planner chose the pose for their grasps, the map's threshold was for the stop
        system = "basic" if goal.fruit_ids is not None else goal.system
        check = None if self._config.decision == "map" else (
            lambda fruit, point: solve_grasp(crop.picking(fruit), point, arm.joints())
            is not None)
        return select(system, ids, map_to_arm_base(points, base), tcp[0], self._maps.rmap,
                      SHOULDER_IN_LINK0, self._radius, self._config.criterion, check,
                      fallen=points[:, 2] < self._config.fallen_below_m)

    def _picker(self, scene: PlanningScene) -> Picker:
        return Picker(scene, np.array(self._config.drop_joints),
                      MotionSettings(seed=self._config.plan_seed), self._config.servo)

    def _stow(self, picker: Picker, arm: FabricArm, spent: MissionClock) -> None:
        """Fold the arm over the base, where the base may drive and turn."""
        try:
            spent.add(picker.move_to(arm, np.array(self._config.stow_joints)), 0.0, 0)
        except (MotionPlanningError, ArmFailed) as exc:
            raise Aborted(f"the arm could not fold for driving: {exc}",
                          getattr(exc, "lost_to", None)) from exc

    def _attempt(self, run: GoalRun, c: Candidate, picker: Picker, arm: FabricArm,
                 spent: MissionClock) -> FruitOutcome:
        def outcome(kind: str, reason: str, seconds: float = 0.0,
                    code: FailureCode | None = None, skip: SkipReason | None = None,
                    correction_m: float | None = None) -> FruitOutcome:
            return FruitOutcome(fruit_id=c.fruit_id, outcome=kind, reason=reason,
                                position_map=run.positions[c.fruit_id], crs=round(c.crs, 4),
                                hi=round(c.hi, 6), ri=round(c.ri, 6), mi=round(c.mi, 6),
                                sim_seconds=round(seconds, 3), code=code, skip=skip,
                                correction_m=None if correction_m is None
                                else round(correction_m, 4))

        if run.goal.cancel_requested.is_set():
            return outcome("skipped", "harvest canceled", skip=SkipReason.CANCELED)
        if c.fruit_id in self._tried:
            return outcome("skipped", "attempted already", skip=SkipReason.ATTEMPTED_ALREADY)
        if not c.attempt:
            return outcome("skipped", c.reason, skip=c.skip)
        self._tried.add(c.fruit_id)
        try:
            result = picker.pick(arm, c.position_link0,
                                 lambda phase: run.feedback(phase, c.fruit_id),
                                 FabricEye(self._node, self._robot, self._config))
        except Canceled:
            return outcome("failed", "harvest canceled")
        if result.lost_to is not None:  # the simulator (or perception) went under the pick
            raise Aborted(f"{c.fruit_id}: {result.reason}", result.lost_to)
        seconds = spent.add(result.motion_s, result.compute_s, result.grips, result.captures)
        if result.phases == ["plan"]:  # no grasp to try: the arm never moved for it
            return outcome("skipped", result.reason, seconds, skip=SkipReason.NO_GRASP)
        run.harvested += result.harvested
        kind = "harvested" if result.harvested else "failed"
        position = run.positions[c.fruit_id]
        self._node.publish(self._node.keys.harvest_markers, SceneUpdate, **markers.outcome(
            Time.now(), c.fruit_id,
            np.array([position.x, position.y, position.z]), kind, result.reason))
        code = FailureCode.LOST_FROM_VIEW if result.lost_from_view else None
        return outcome(kind, result.reason, seconds, code, correction_m=result.correction_m)

    def _empty_gripper(self, picker: Picker, arm: FabricArm, spent: MissionClock) -> None:
        """A fruit still in the gripper (a pick cut short by a restart of this service or the
        simulator) goes to the bin first, so the next grasp starts empty."""
        try:
            if not arm.holding():
                return
            log.warning("the gripper holds a fruit from a pick cut short: to the bin first")
            seconds = picker.move_to(arm, np.array(self._config.drop_joints))
            spent.add(seconds, 0.0, 1 if arm.release() else 0)
        except (MotionPlanningError, ArmFailed) as exc:
            raise Aborted(f"the gripper holds a fruit that could not go to the bin: {exc}",
                          getattr(exc, "lost_to", None)) from exc

    def _ask_fruits(self, query: FruitQuery) -> FruitList:
        try:
            return self._node.request(self._node.keys.fruits, query, FruitList,
                                      timeout=self._config.request_timeout_s)
        except RequestError as exc:  # its code says whether perception was restarting
            raise Aborted(f"no fruits from perception: {exc}", exc.code) from exc

    def _next_best_views(self, tree_id: str, base: Pose2D, spent: MissionClock) -> tuple:
        """The other views worth taking at this tree's stop, by what the first left unseen
        (all of them where the canopy record cannot be had)."""
        started = time.perf_counter()
        first = self._config.views.first_views
        others = [i for i in range(len(self._config.look_joints)) if i not in first]
        try:
            record = self._stations.canopy(tree_id)
        except Rejected as exc:
            log.warning("every view: %s", exc)
            chosen = others
        else:
            chosen = next_best_views(record, base, self._stations.cameras, others,
                                     self._config.views.lens(), self._config.views.planning())
        spent.add(0.0, time.perf_counter() - started, 0)
        log.info("%s: views %s after %s", tree_id, chosen, list(first))
        return tuple(self._config.look_joints[i] for i in chosen)

    def _look_from(self, views: tuple, forget: bool, spent: MissionClock, picker: Picker,
                   arm: FabricArm) -> int:
        """Look from each view in turn; perception fuses them (from scratch on a new tree, when
        `forget`). The queries are deferred: perception detects in one view's image while the
        arm moves to the next. Returns how many views were taken."""
        captured = 0
        for i, view in enumerate(views):
            try:
                seconds = picker.move_to(arm, np.array(view))
            except (MotionPlanningError, ArmFailed) as exc:
                log.warning("view %d skipped: %s", i + 1, exc)
                continue
            spent.add(seconds, 0.0, 0)
            self._ask_fruits(FruitQuery(forget=forget and not captured, defer=True))
            captured += 1
            spent.add(0.0, 0.0, 0, captures=1)
        return captured

    def _fused(self, captured: int) -> FruitList:
        """The fruits of every view taken, with a last query that takes no image."""
        if not captured:
            raise Aborted("no view of the tree could be reached")
        fruits = self._ask_fruits(FruitQuery(capture=False))
        self._known = {f.id: np.array([f.position_map.x, f.position_map.y, f.position_map.z])
                       for f in fruits.fruits}
        return fruits
