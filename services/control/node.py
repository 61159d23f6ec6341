"""The mission executor: runs a tour as an action, driving navigation from stop to stop."""

from __future__ import annotations

import logging
import math
import threading
import time
from pathlib import Path

from fabric.action import ActionClient, ActionServer, ClientGoal, GoalRejected, ServerGoal
from fabric.node import Node, RequestError
from schemas.action import GoalStatus
from schemas.canopy import CanopyQuery, CanopyReport
from schemas.failure import FailureCode
from schemas.geometry import Pose2D
from schemas.harvest import (
    HarvestFeedback,
    HarvestGoal,
    HarvestResult,
    PlanFruit,
    StationPlan,
    StationRequest,
    ViewStation,
    ViewStationPlan,
    ViewStationRequest,
)
from schemas.mission import MissionFeedback, MissionGoal, MissionResult, StopReport
from schemas.navigation import NavigateFeedback, NavigateGoal, NavigateResult
from schemas.perception import FruitList, FruitQuery
from schemas.sim import BaseState, Clock
from schemas.world import load_world
from services.control.config import ControlConfig
from services.control.journal import Journal, read_journal, write_journal
from services.control.retry import (
    SETTLE_S,
    Drive,
    harvest_met_a_restart,
    met_a_restart,
    orphaned,
)
from services.control.tour import Stop, plan_tour, stop_errors

log = logging.getLogger(__name__)

REQUIRED_SERVICES = ("sim", "navigation")  # a tour cannot start without them
LIVELINESS_GRACE_S = 1.0  # how long a goal waits for a service's token before it is refused
HARVESTERS = ("perception", "harvest")  # nor a harvest without these
POSE_WAIT_S = 5.0  # wall seconds control waits for a first base state before it is ready
# wall seconds the pose a stop is judged by may take to catch up with the state navigation
# ended the goal on (unpaced, one that lags by a few ms is decimetres behind)
SETTLED_WAIT_S = 2.0


class ControlService:
    """Reads the world file once, at start, so a bad one stops the service before it serves."""

    def __init__(self, node: Node, config: ControlConfig) -> None:
        self._node, self._config = node, config
        self._world = load_world(config.world)
        self._lock = threading.Lock()
        self._pose: Pose2D | None = None
        self._pose_time = -1.0  # the sim time of the base state self._pose is from
        self._pose_changed = threading.Condition(self._lock)
        self._settled_sim_s: float | None = None  # when the last drive ended, for the harvest
        self._posed = threading.Event()
        self._sim_time = 0.0
        self._base_states = node.subscribe(node.keys.base_state, BaseState, self._on_base_state)
        self._clock = node.subscribe(node.keys.clock, Clock, self._on_clock)
        self._navigate = ActionClient(node, node.keys.navigate, NavigateGoal, NavigateFeedback,
                                      NavigateResult)
        self._alive: set[str] = set()
        self._alive_changed = threading.Condition(self._lock)
        self._liveliness = node.watch_liveliness(node.keys.alive_any, self._on_liveliness)
        self._harvest = ActionClient(node, node.keys.harvest, HarvestGoal, HarvestFeedback,
                                     HarvestResult)
        self._mission = ActionServer(node, node.keys.mission, MissionGoal, MissionFeedback,
                                     MissionResult, self._execute, validate=self._validate)

    def run(self) -> None:
        # ready once the base's pose is known (the simulator, starting beside control, sends it
        # at 25 Hz of sim time: at 1x while idle that is 40 ms of wall time), so a mission sent
        # the moment control is up is not refused for want of it
        if not self._posed.wait(POSE_WAIT_S):
            log.warning("no base state within %.0f s: ready without one", POSE_WAIT_S)
        self._node.announce()
        self._node.shutdown.wait()

    def _on_liveliness(self, key: str, alive: bool) -> None:
        service = key.split("/")[-2]
        with self._alive_changed:
            (self._alive.add if alive else self._alive.discard)(service)
            self._alive_changed.notify_all()

    def _wait_alive(self, service: str, timeout: float) -> bool:
        with self._alive_changed:
            return self._alive_changed.wait_for(lambda: service in self._alive, timeout)

    def _on_base_state(self, message: BaseState) -> None:
        with self._lock:
            self._pose, self._pose_time = message.pose, message.sim_time
            self._pose_changed.notify_all()
        self._posed.set()

    def _on_clock(self, message: Clock) -> None:
        with self._lock:
            self._sim_time = message.sim_time

    def _validate(self, goal: MissionGoal) -> str | None:
        if goal.resume:
            try:
                journal = self._read_journal()
            except ValueError as exc:
                return str(exc)
            if journal is None or journal.finished:
                return "no mission to resume: the journal holds none that a crash cut short"
            goal = journal.goal
        try:
            plan_tour(self._world, goal.tree_ids, goal.sides)
        except ValueError as exc:
            return str(exc)
        required = REQUIRED_SERVICES + (HARVESTERS if goal.kind == "harvest" else ())
        with self._alive_changed:
            # a token the supervisor has seen may reach this watch a moment later (measured:
            # a demo's first goal refused under load, the fleet up and the token in flight)
            self._alive_changed.wait_for(lambda: all(s in self._alive for s in required),
                                         LIVELINESS_GRACE_S)
            down = [s for s in required if s not in self._alive]
            posed = self._pose is not None
        if down:
            return (f"{' and '.join(down)} not running (no liveliness token): "
                    "`orchard status` shows why")
        return None if posed else "no base state from the simulator yet"

    def _read_journal(self) -> Journal | None:
        path = self._config.journal_path
        return None if path is None else read_journal(Path(path))

    def _execute(self, goal: ServerGoal[MissionGoal, MissionFeedback]) -> MissionResult:
        """The tour, part by part (journal.py), each written to the journal once done; a
        resumed mission skips the parts its journal has done and goes on with its reports."""
        journal = self._read_journal() if goal.goal.resume else None
        journal = journal or Journal(goal=goal.goal)
        mission, done = journal.goal, set(journal.done)
        stops = plan_tour(self._world, mission.tree_ids, mission.sides)
        started_wall, started_sim = time.monotonic(), self._sim_time
        harvesting = mission.kind == "harvest"
        # the paper's protocol: irm relocates for what the lane's stops could not see as well
        seeking = harvesting and mission.system == "irm" and mission.sides == "lane"
        if seeking and not done:
            self._canopy(CanopyQuery(reset=True))
        reports: list[StopReport] = list(journal.stops)
        prior_sim, prior_wall = journal.sim_seconds, journal.wall_seconds

        def record(part: str | None, finished: bool = False) -> None:
            nonlocal journal
            if part is not None:
                done.add(part)
            journal = journal.model_copy(update={
                "done": journal.done + ([part] if part is not None else []),
                "stops": list(reports), "finished": finished,
                "sim_seconds": round(prior_sim + self._sim_time - started_sim, 3),
                "wall_seconds": round(prior_wall + time.monotonic() - started_wall, 3)})
            if self._config.journal_path is not None:
                write_journal(Path(self._config.journal_path), journal)

        record(None)  # a crash from here on leaves a mission to resume
        far: list[tuple[int, ViewStation]] = []  # views from the other lane, for later
        for index, stop in enumerate(stops):
            if goal.cancel_requested.is_set():
                break
            part = f"{stop.side}:{stop.tree_id}"
            if part in done:
                if seeking and f"views:{stop.tree_id}" not in done:
                    far += [(index, station) for station in self._view_stations(stop)[1]]
                continue
            report = self._visit(goal, index, len(stops), stop, look=not harvesting)
            reports.append(report)
            if harvesting and report.reached:
                reports[-1] = self._harvest_here(goal, report, new_tree=True)
                if mission.system == "irm":
                    reports += self._harvest_stations(goal, index, len(stops), reports[-1])
            if seeking and report.reached:
                here, there = self._view_stations(stop)
                for station in here:
                    reports += self._harvest_view(goal, index, len(stops), stop, station, False)
                far += [(index, station) for station in there]
            record(part)
        # round the row's end once, then each tree's far views in reverse order (no drive back)
        back = far[::-1]
        for k, (index, station) in enumerate(back):
            if goal.cancel_requested.is_set():
                break
            reports += self._harvest_view(goal, index, len(stops), stops[index], station, True)
            if k + 1 == len(back) or back[k + 1][0] != index:  # the tree's last one
                record(f"views:{stops[index].tree_id}")
        if seeking:
            self._canopy(CanopyQuery())  # the recording's last word on what stayed unseen
        record(None, finished=not goal.cancel_requested.is_set())
        return MissionResult(kind=mission.kind, system=mission.system if harvesting else None,
                             stops=reports, sim_seconds=journal.sim_seconds,
                             wall_seconds=journal.wall_seconds)

    def _canopy(self, query: CanopyQuery) -> None:
        """Ask perception's canopy record (a reset at a new mission: it starts empty)."""
        try:
            self._node.request(self._node.keys.canopy, query, CanopyReport,
                               timeout=self._config.harvest_timeout_s)
        except RequestError as exc:
            log.warning("the canopy record did not answer: %s", exc)

    def _view_stations(self, stop: Stop) -> tuple[list[ViewStation], list[ViewStation]]:
        """Where to look from for what this stop's views did not see: the stations in this
        lane, and those in the other."""
        try:
            plan = self._node.request(self._node.keys.view_stations,
                                      ViewStationRequest(tree_id=stop.tree_id), ViewStationPlan,
                                      timeout=self._config.harvest_timeout_s)
        except RequestError as exc:
            log.warning("%s: no view stations: %s", stop.tree_id, exc)
            return [], []
        log.info("%s: %d unseen canopy voxels; view stations %s", stop.tree_id,
                 plan.unseen_voxels, [(round(s.gain_voxels), s.views) for s in plan.stations])
        same = [math.cos(s.pose.yaw - stop.target.yaw) > 0 for s in plan.stations]
        return ([s for s, here in zip(plan.stations, same, strict=True) if here],
                [s for s, here in zip(plan.stations, same, strict=True) if not here])

    def _harvest_view(self, goal: ServerGoal, index: int, count: int, stop: Stop,
                      station: ViewStation, far: bool) -> list[StopReport]:
        """Drive to a view station, look from its views, harvest what is then in reach, and
        plan stations for what is seen but not; from the other lane the fruits are perceived
        anew (the ones from this lane were of the tree visited last)."""
        side = "far" if far else stop.side
        report = self._visit(goal, index, count, Stop(stop.tree_id, station.pose, side),
                             look=False).model_copy(update={"station": True})
        if not report.reached:
            return [report]
        report = self._harvest_here(goal, report, new_tree=far, views=station.views)
        return [report, *self._harvest_stations(goal, index, count, report)]

    def _harvest_here(self, goal: ServerGoal, report: StopReport, new_tree: bool,
                      fruit_ids: list[str] | None = None,
                      views: list[int] | None = None) -> StopReport:
        """Ask the harvest service to pick here; the report with its outcomes. A harvest lost
        to a restart is sent again once the services are back, a bounded number of times, as
        a retry (perceiving afresh: the restarted harvest knows nothing of what it tried, and
        what is in the bin is no longer on the tree to be seen)."""
        for attempt in range(self._config.harvest_retries + 1):
            done = self._harvest_once(goal, report, HarvestGoal(
                system=goal.goal.system, tree_id=report.tree_id, fruit_ids=fruit_ids,
                new_tree=new_tree, retry=attempt > 0, views=views,
                base_after_sim_s=self._settled_sim_s))
            if (not harvest_met_a_restart(done.code) or goal.cancel_requested.is_set()
                    or attempt == self._config.harvest_retries):
                return done
            log.warning("%s: %s; sending the harvest again (%d of %d)", report.tree_id,
                        done.reason, attempt + 1, self._config.harvest_retries)
            if orphaned(done.code):
                _cancel_orphan(self._harvest)
            for service in ("sim", *HARVESTERS):
                if not self._wait_alive(service, self._config.service_return_timeout_s):
                    return done.model_copy(update={"reason": f"{done.reason}; {service} did "
                                                   "not come back within "
                                                   f"{self._config.service_return_timeout_s:g} s"})
            if goal.cancel_requested.wait(SETTLE_S):
                return done
        raise AssertionError("unreachable")

    def _harvest_once(self, goal: ServerGoal, report: StopReport,
                      request: HarvestGoal) -> StopReport:
        try:
            handle = self._harvest.send_goal(request)
        except GoalRejected as exc:
            return report.model_copy(update={"reason": f"harvest refused: {exc}",
                                             "code": exc.code, "harvest_failed": True})
        deadline = time.monotonic() + self._config.harvest_timeout_s
        while not handle.wait(0.25):
            if goal.cancel_requested.is_set() or time.monotonic() > deadline:
                _cancel_quietly(handle)
                break
        try:
            result = handle.result(timeout=5.0)
        except TimeoutError:
            return report.model_copy(update={"reason": "the harvest did not end",
                                             "code": FailureCode.TIMEOUT, "harvest_failed": True})
        if result.result is None:
            canceled = goal.cancel_requested.is_set()  # the mission's cancel: not a fault
            return report.model_copy(update={"reason": f"harvest {result.status.value}: "
                                                       f"{result.reason}", "code": result.code,
                                             "harvest_failed": not canceled})
        outcomes = result.result.outcomes
        return report.model_copy(update={
            "outcomes": outcomes, "harvest_seconds": result.result.sim_seconds,
            "fruits_perceived": len(outcomes)})

    def _harvest_stations(self, goal: ServerGoal, index: int, count: int,
                          nominal: StopReport) -> list[StopReport]:
        """irm: the fruits ruled out from the nominal stop (by the map, or for want of a grasp
        among the trees), from stations planned by inverse reachability (a station whose
        footprint is blocked is never proposed)."""
        left = [o for o in nominal.outcomes if o.outcome == "skipped"
                and o.code in (FailureCode.BELOW_THRESHOLD, FailureCode.NO_GRASP)]
        if not left or goal.cancel_requested.is_set():
            return []
        try:
            # touring both sides, or from a view station, each side's stations are kept to its
            # lane: the other lane's visit sees those fruits from nearer than a drive round the
            # row's end would
            keep = goal.goal.sides == "both" or nominal.station
            facing = nominal.target.yaw if keep else None
            plan = self._node.request(self._node.keys.stations, StationRequest(fruits=[
                PlanFruit(id=o.fruit_id, position_map=o.position_map) for o in left],
                facing_yaw=facing), StationPlan, timeout=self._config.harvest_timeout_s)
        except RequestError as exc:
            log.warning("%s: no stations: %s", nominal.tree_id, exc)
            return []
        reports = []
        for station in plan.stations:
            if goal.cancel_requested.is_set():
                break
            stop = Stop(nominal.tree_id, station.pose, nominal.side)
            report = self._visit(goal, index, count, stop, look=False)
            report = report.model_copy(update={"station": True})
            if report.reached:
                report = self._harvest_here(goal, report, new_tree=False,
                                            fruit_ids=station.fruit_ids)
            reports.append(report)
        return reports

    def _visit(self, goal: ServerGoal, index: int, count: int, stop: Stop,
               look: bool = True) -> StopReport:
        def relay(feedback: NavigateFeedback) -> None:
            goal.publish_feedback(MissionFeedback(
                stop_index=index, stop_count=count, tree_id=stop.tree_id, phase=feedback.phase,
                pose=feedback.pose, distance_remaining_m=feedback.distance_remaining_m))

        started = self._sim_time
        log.info("stop %d/%d: %s at %s", index + 1, count, stop.tree_id, stop.target)
        drive = self._drive(goal, stop, relay)
        settled = drive.settled_sim_s
        with self._lock:
            if settled is not None and not self._pose_changed.wait_for(
                    lambda: self._pose_time >= settled, SETTLED_WAIT_S):
                log.warning("no base state from sim time %.2f s within %g s: judging the stop by "
                            "the one from %.2f s", settled, SETTLED_WAIT_S, self._pose_time)
            pose, self._settled_sim_s = self._pose, settled
        assert pose is not None  # the goal was validated only once a pose had come
        position_error, yaw_error = stop_errors(pose, stop.target)
        reached = (drive.status is GoalStatus.SUCCEEDED
                   and position_error <= self._config.accept_position_error_m
                   and yaw_error <= self._config.accept_yaw_error_deg)
        seen = self._look() if look and reached and self._config.look_at_stops else None
        return StopReport(tree_id=stop.tree_id, target=stop.target, side=stop.side,
                          reached=reached,
                          position_error_m=round(position_error, 4),
                          yaw_error_deg=round(yaw_error, 3),
                          sim_seconds=round(self._sim_time - started, 3), fruits_perceived=seen,
                          reason=drive.reason, code=drive.code)

    def _look(self) -> int | None:
        """How many fruits the fruit service sees of this tree (it forgets the last one's);
        the image and its detections go to the recording."""
        try:
            reply = self._node.request(self._node.keys.fruits, FruitQuery(forget=True),
                                       FruitList, timeout=10.0)
        except RequestError as exc:
            log.warning("no fruits perceived: %s", exc)
            return None
        return len(reply.fruits)

    def _drive(self, goal: ServerGoal, stop: Stop, relay) -> Drive:
        """Send the stop's goal; send it again, a bounded number of times, when navigation or
        the simulator restarted under it (services/control/retry.py), once the restarted
        service is back."""
        for attempt in range(self._config.navigate_retries + 1):
            drive = self._drive_once(goal, stop, relay)
            if not met_a_restart(drive) or attempt == self._config.navigate_retries:
                return drive
            log.warning("stop %s: %s; sending the goal again (%d of %d)", stop.tree_id,
                        drive.reason, attempt + 1, self._config.navigate_retries)
            if orphaned(drive.code):
                _cancel_orphan(self._navigate)
            for service in REQUIRED_SERVICES:
                if not self._wait_alive(service, self._config.service_return_timeout_s):
                    return drive._replace(reason=f"{drive.reason}; {service} did not come back "
                                          f"within {self._config.service_return_timeout_s:g} s")
            if goal.cancel_requested.wait(SETTLE_S):
                return Drive(GoalStatus.CANCELED, "mission canceled")
        raise AssertionError("unreachable")

    def _drive_once(self, goal: ServerGoal, stop: Stop, relay) -> Drive:
        request = NavigateGoal(
            target=stop.target,
            position_tolerance_m=self._config.stop_position_tolerance_m,
            yaw_tolerance_rad=math.radians(self._config.stop_yaw_tolerance_deg))
        try:
            handle = self._navigate.send_goal(request, relay)
        except GoalRejected as exc:
            return Drive(GoalStatus.ABORTED, f"navigation rejected the goal: {exc}", exc.code)
        deadline = time.monotonic() + self._config.navigate_timeout_s
        while not handle.wait(0.25):
            if goal.cancel_requested.is_set() or time.monotonic() > deadline:
                _cancel_quietly(handle)
                if goal.cancel_requested.is_set():
                    return Drive(GoalStatus.CANCELED, "mission canceled")
                return Drive(GoalStatus.CANCELED, "navigation timed out", FailureCode.TIMEOUT)
        result = handle.result(timeout=1.0)
        return Drive(result.status, result.reason, result.code,
                     None if result.result is None else result.result.sim_time)


def _cancel_orphan(client: ActionClient) -> None:
    """Cancel the goal a crashed executor left running on `client`'s server, and give it a
    moment to stop."""
    try:
        client.cancel_active()
    except RequestError as exc:
        log.warning("could not cancel the orphaned goal: %s", exc)
    time.sleep(SETTLE_S)


def _cancel_quietly(handle: ClientGoal) -> None:
    """Cancel, and give it a moment; a navigation that is gone cannot be canceled, nor need be."""
    try:
        handle.cancel()
    except RequestError as exc:
        log.warning("cancel not delivered: %s", exc)
    handle.wait(5.0)
