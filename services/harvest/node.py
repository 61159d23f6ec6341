"""The harvest service: the harvest action (pick the perceived fruits from where the base stands)
and the station planner (base poses by inverse reachability for fruits out of reach).

It sees what a robot has: perception's fruits, joint states, the base's pose estimate and clock,
the gripper's contact (holding or not) and the surveyed orchard; never the fruits' truth.
Mission time counts what the robot spends: the arm's simulated motion, the fixed capture and
gripper costs, and the wall time of its own planning.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

import description
from fabric.action import (
    Aborted,
    ActionClient,
    ActionServer,
    ClientGoal,
    GoalRejected,
    ServerGoal,
)
from fabric.node import Node, RequestError
from schemas.action import GoalStatus
from schemas.base import Time
from schemas.geometry import Pose2D
from schemas.harvest import (
    FruitOutcome,
    HarvestFeedback,
    HarvestGoal,
    HarvestResult,
    Station,
    StationPlan,
    StationRequest,
)
from schemas.perception import FruitList, FruitQuery, SceneUpdate
from schemas.sim import (
    ArmTrajectoryFeedback,
    ArmTrajectoryGoal,
    ArmTrajectoryResult,
    BaseState,
    GripperAction,
    GripperRequest,
    GripperResponse,
    JointState,
)
from schemas.world import load_world
from services.harvest import markers
from services.harvest.arm.kinematics import arm_kinematics
from services.harvest.config import HarvestConfig
from services.harvest.pick.grasp_pose import solve_grasp
from services.harvest.pick.motion import MotionPlanningError, MotionSettings
from services.harvest.pick.scene import (
    PlanningScene,
    arm_base_to_map,
    map_to_arm_base,
    tree_obstacles,
)
from services.harvest.pick.timing import TimedPath
from services.harvest.picking import ArmFailed, Canceled, Picker
from services.harvest.placement.config import BasePlanConfig
from services.harvest.placement.plan import FruitTarget
from services.harvest.placement.planner import PlanningMaps, WorldContext, plan_bases
from services.harvest.selection import Candidate, select, views_towards, workspace_radius

log = logging.getLogger(__name__)
SHOULDER_IN_LINK0 = np.array([0.0, 0.0, description.SHOULDER_HEIGHT_IN_LINK0])
CANCEL_POLL_S = 0.01  # how often a playing arm motion looks for a cancel of the harvest
PATH_EVERY = 5  # trajectory samples (0.02 s apart) per point of the path shown in a recording


class HarvestService:
    def __init__(self, node: Node, config: HarvestConfig) -> None:
        self._node, self._config = node, config
        self._world = load_world(config.world)
        self._maps = PlanningMaps.load(config.map_path, BasePlanConfig(
            footprint_margin_m=config.station_margin_m))
        self._context = WorldContext.build(self._world, self._maps)
        self._radius = workspace_radius(self._maps.rmap, SHOULDER_IN_LINK0)
        self._lock = threading.Lock()
        self._joints: np.ndarray | None = None
        self._base: Pose2D | None = None
        self._tried: set[str] = set()  # fruit ids attempted at this tree: never twice
        self._known: dict[str, np.ndarray] = {}  # the last perceived fruits, in map
        self._subscriptions = [
            node.subscribe(node.keys.joint_states, JointState, self._on_joints),
            node.subscribe(node.keys.base_state, BaseState, self._on_base)]
        self._arm = ActionClient(node, node.keys.arm, ArmTrajectoryGoal, ArmTrajectoryFeedback,
                                 ArmTrajectoryResult)
        self._stations = node.serve(node.keys.stations, StationRequest, self._on_stations)
        self._harvest = ActionServer(node, node.keys.harvest, HarvestGoal, HarvestFeedback,
                                     HarvestResult, self._execute, validate=self._validate)

    def run(self) -> None:
        self._node.announce()
        log.info("harvest ready: workspace radius %.2f m, CRS threshold %.3f (%gth pct)",
                 self._radius, self._maps.rmap.threshold(self._config.percentile),
                 self._config.percentile)
        self._node.shutdown.wait()

    def _on_joints(self, message: JointState) -> None:
        with self._lock:
            self._joints = np.array(message.position)

    def _on_base(self, message: BaseState) -> None:
        with self._lock:
            self._base = message.pose

    def _validate(self, goal: HarvestGoal) -> str | None:
        with self._lock:
            ready = self._joints is not None and self._base is not None
        return None if ready else "no joint or base state from the simulator yet"

    # --- stations
    def _on_stations(self, request: StationRequest) -> StationPlan:
        with self._lock:
            base = self._base
        start = (base.x, base.y) if base is not None else None
        fruits = [FruitTarget(f.id, (f.position_map.x, f.position_map.y, f.position_map.z))
                  for f in request.fruits]
        plan = plan_bases(fruits, self._world, self._maps, start=start, context=self._context,
                          facing=request.facing_yaw, grasp_check=self._pick_check())
        stations = [Station(pose=Pose2D(x=s.base[0], y=s.base[1], yaw=s.base[2]),
                            fruit_ids=s.fruit_ids) for s in plan.stations]
        return StationPlan(header=self._node.header(self._node.keys.stations), stations=stations,
                           unreachable=[u["id"] for u in plan.unreachable])

    def _pick_check(self):
        """The pick's own grasp test (its IK, with the trees' trunks and branches, which the
        map's model lacks) at a candidate station, from the stowed arm; one scene per pose."""
        scenes: dict[tuple[float, float, float], tuple[Pose2D, PlanningScene]] = {}
        stow = np.array(description.STOW_JOINTS)

        def check(base: tuple[float, float, float], fruit: np.ndarray) -> bool:
            if base not in scenes:
                pose = Pose2D(x=base[0], y=base[1], yaw=base[2])
                scenes[base] = pose, PlanningScene(tree_obstacles(self._world.trees, pose))
            pose, scene = scenes[base]
            return solve_grasp(scene, map_to_arm_base(fruit[None], pose)[0], stow) is not None

        return check

    # --- harvesting
    def _execute(self, goal: ServerGoal[HarvestGoal, HarvestFeedback]) -> HarvestResult:
        spent = _Clock(self._config)
        with self._lock:
            base = self._base
        assert base is not None
        arm = _FabricArm(self, goal)
        picker = Picker(PlanningScene(tree_obstacles(self._world.trees, base)),
                        np.array(self._config.drop_joints), MotionSettings(
                            seed=self._config.plan_seed))
        goal.publish_feedback(HarvestFeedback(phase="perceive", recognised=0, harvested=0,
                                              remaining=0))
        wanted = goal.goal.fruit_ids
        views = self._config.look_joints if wanted is None else self._views_towards(wanted, base)
        try:
            perceived = self._perceive(goal.goal.forget, views, spent, picker, arm)
        except Canceled:
            return HarvestResult(outcomes=[], sim_seconds=round(spent.total, 3))
        fruits = [f for f in perceived.fruits if wanted is None or f.id in wanted]
        points = np.array([[f.position_map.x, f.position_map.y, f.position_map.z]
                           for f in fruits]).reshape(-1, 3)
        tcp, _ = arm_kinematics().tool_pose(arm.joints()[None])  # the camera rides beside it
        # at a station planned for them, its fruits are attempted as far as the arm reaches:
        # the planner chose the pose for their grasps, the map's threshold was for the stop
        system = "basic" if wanted is not None else goal.goal.system
        candidates = select(system, [f.id for f in fruits],
                            map_to_arm_base(points, base), tcp[0], self._maps.rmap,
                            SHOULDER_IN_LINK0, self._radius, self._config.percentile)
        run = _GoalRun(goal, {f.id: f.position_map for f in fruits}, len(candidates))
        for candidate in candidates:
            run.outcomes.append(self._attempt(run, candidate, picker, arm, spent))
        run.feedback("done", None)
        return HarvestResult(outcomes=run.outcomes, sim_seconds=round(spent.total, 3))

    def _attempt(self, run: _GoalRun, c: Candidate, picker: Picker, arm: _FabricArm,
                 spent: _Clock) -> FruitOutcome:
        def outcome(kind: str, reason: str, seconds: float = 0.0) -> FruitOutcome:
            return FruitOutcome(fruit_id=c.fruit_id, outcome=kind, reason=reason,
                                position_map=run.positions[c.fruit_id], crs=round(c.crs, 4),
                                hi=round(c.hi, 4), sim_seconds=round(seconds, 3))

        if run.goal.cancel_requested.is_set():
            return outcome("skipped", "harvest canceled")
        if c.fruit_id in self._tried:
            return outcome("skipped", "attempted already")
        if not c.attempt:
            return outcome("skipped", c.reason)
        self._tried.add(c.fruit_id)
        try:
            result = picker.pick(arm, c.position_link0,
                                 lambda phase: run.feedback(phase, c.fruit_id))
        except Canceled:
            return outcome("failed", "harvest canceled")
        seconds = spent.add(result.motion_s, result.compute_s, result.grips)
        run.harvested += result.harvested
        kind = "harvested" if result.harvested else "failed"
        position = run.positions[c.fruit_id]
        self._node.publish(self._node.keys.harvest_markers, SceneUpdate, **markers.outcome(
            Time.now(), c.fruit_id,
            np.array([position.x, position.y, position.z]), kind, result.reason))
        return outcome(kind, result.reason, seconds)

    def _views_towards(self, fruit_ids: list[str], base: Pose2D) -> tuple:
        """At a station: the `station_views` look poses whose camera points nearest the planned
        fruits (it looks along the tcp's approach axis), best first; all when none is known."""
        known = [self._known[i] for i in fruit_ids if i in self._known]
        views = self._config.look_joints
        if not known:
            return views
        target = map_to_arm_base(np.mean(known, axis=0)[None], base)[0]
        return views_towards(views, target, self._config.station_views)

    def _perceive(self, forget: bool, views: tuple, spent: _Clock, picker: Picker,
                  arm: _FabricArm) -> FruitList:
        """Look from each view in turn; perception fuses them (from scratch on a new tree)."""
        if forget:
            self._tried.clear()
        fruits = None
        for i, view in enumerate(views):
            try:
                seconds = picker.move_to(arm, np.array(view))
            except (MotionPlanningError, ArmFailed) as exc:
                log.warning("view %d skipped: %s", i + 1, exc)
                continue
            spent.add(seconds, 0.0, 0)
            try:
                fruits = self._node.request(
                    self._node.keys.fruits, FruitQuery(forget=forget and fruits is None),
                    FruitList, timeout=self._config.request_timeout_s)
            except RequestError as exc:
                raise Aborted(f"no fruits from perception: {exc}") from exc
            spent.add(0.0, 0.0, 0, captures=1)
        if fruits is None:
            raise Aborted("no view of the tree could be reached")
        self._known = {f.id: np.array([f.position_map.x, f.position_map.y, f.position_map.z])
                       for f in fruits.fruits}
        return fruits


class _GoalRun:
    """One harvest goal's progress, for its feedback."""

    def __init__(self, goal: ServerGoal, positions: dict, candidates: int) -> None:
        self.goal, self.positions, self.candidates = goal, positions, candidates
        self.outcomes: list[FruitOutcome] = []
        self.harvested = 0

    def feedback(self, phase: str, fruit: str | None) -> None:
        self.goal.publish_feedback(HarvestFeedback(
            phase=phase, recognised=len(self.positions), harvested=self.harvested,
            remaining=self.candidates - len(self.outcomes), current_fruit=fruit))


class _Clock:
    """Mission time of one goal: arm motion, planning, fixed capture and gripper costs."""

    def __init__(self, config: HarvestConfig) -> None:
        self._config, self.total = config, 0.0

    def add(self, motion_s: float, compute_s: float, grips: int, captures: int = 0) -> float:
        seconds = (motion_s + compute_s + grips * self._config.grip_cost_s
                   + captures * self._config.capture_cost_s)
        self.total += seconds
        return seconds


class _FabricArm:
    """The simulated arm and gripper over the fabric, stopped at once on cancel."""

    def __init__(self, service: HarvestService, goal: ServerGoal) -> None:
        self._service, self._goal = service, goal

    def joints(self) -> np.ndarray:
        with self._service._lock:
            joints = self._service._joints
        assert joints is not None
        return joints.copy()

    def move(self, trajectory: TimedPath) -> float:
        if len(trajectory.times) < 2:
            return 0.0
        self._show(trajectory)
        try:
            handle = self._service._arm.send_goal(ArmTrajectoryGoal(
                points=trajectory.goal_points()))
        except GoalRejected as exc:
            raise ArmFailed(f"the arm refused the trajectory: {exc}") from exc
        return self._wait(handle)

    def _show(self, trajectory: TimedPath) -> None:
        """The tcp's path in `map` (a point every PATH_EVERY samples and the end) to the
        recording, before the arm plays it."""
        service = self._service
        with service._lock:
            base = service._base
        if base is None:
            return
        picked = np.unique(np.append(np.arange(0, len(trajectory.times), PATH_EVERY),
                                     len(trajectory.times) - 1))
        tcp, _ = arm_kinematics().tool_pose(trajectory.positions[picked])
        node = service._node
        node.publish(node.keys.harvest_markers, SceneUpdate, **markers.motion(
            Time.now(), arm_base_to_map(tcp, base)))

    def _wait(self, handle: ClientGoal) -> float:
        deadline = time.monotonic() + self._service._config.arm_timeout_s
        while not handle.wait(CANCEL_POLL_S):
            if self._goal.cancel_requested.is_set():
                handle.cancel()
                handle.wait(2.0)
                raise Canceled()
            if time.monotonic() > deadline:
                handle.cancel()
                raise ArmFailed("the motion did not end in time")
        result = handle.result(timeout=1.0)
        if result.status is not GoalStatus.SUCCEEDED or not result.result.reached:
            raise ArmFailed(result.reason or "the motion did not reach its end")
        return result.result.duration_s

    def grasp(self) -> bool:
        return self._grip(GripperAction.GRASP).holding

    def release(self) -> bool:
        return self._grip(GripperAction.RELEASE).ok

    def _grip(self, action: GripperAction) -> GripperResponse:
        node = self._service._node
        try:
            return node.request(node.keys.gripper, GripperRequest(action=action),
                                GripperResponse, timeout=self._service._config.request_timeout_s)
        except RequestError as exc:
            raise ArmFailed(f"the gripper did not answer: {exc}") from exc

