"""One mission's moves: drive to a stop and judge it, look, harvest there, plan and visit grasp
stations and view stations. Each is a goal or a query to another service; a goal that met a
restart is sent again (retry.py). Which moves a system makes is its strategy's (strategy.py).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Protocol

from fabric.action import ActionClient, ClientGoal, GoalRejected, ServerGoal
from fabric.node import Node, RequestError
from schemas.action import GoalStatus
from schemas.canopy import CanopyQuery, CanopyReport
from schemas.failure import FailureCode
from schemas.geometry import Pose2D
from schemas.harvest import (
    HarvestGoal,
    PlanFruit,
    SkipReason,
    StationPlan,
    StationRequest,
    ViewStation,
    ViewStationPlan,
    ViewStationRequest,
)
from schemas.mission import MissionFeedback, MissionGoal, MissionResult, StopReport
from schemas.navigation import NavigateFeedback, NavigateGoal
from schemas.perception import FruitList, FruitQuery
from services.control.config import ControlConfig
from services.control.journal import InFlight
from services.control.retry import (
    SETTLE_S,
    Drive,
    Fleet,
    Resend,
    harvest_met_a_restart,
    met_a_restart,
    send_until_done,
)
from services.control.tour import Stop, stop_errors

log = logging.getLogger(__name__)

REQUIRED_SERVICES = ("sim", "navigation")  # a tour cannot start without them
HARVESTERS = ("perception", "harvest")  # nor a harvest without these
LOOK_TIMEOUT_S = 10.0
POLL_S = 0.25  # how often a goal's wait looks at the mission's cancel and its deadline
# wall seconds a goal canceled is given to stop, and one that ended to deliver its result (a
# navigation's is already there when its status says it ended)
CANCEL_WAIT_S = 5.0
RESULT_WAIT_S = 5.0
DRIVE_RESULT_WAIT_S = 1.0


class Robot(Protocol):
    """What the executor knows of the robot and the fleet, from their messages."""

    def sim_time(self) -> float: ...

    def pose_after(self, sim_s: float | None) -> Pose2D: ...

    def wait_alive(self, service: str) -> bool: ...


class Flights(Protocol):
    """Where the harvest goal in flight is kept (the journal's ledger): `pending` is the one a
    resumed mission found there, to adopt."""

    pending: InFlight | None

    def sent(self, flight: InFlight | None) -> None: ...


@dataclass(frozen=True)
class Arrival:
    """A stop's report, and the sim time of the base state navigation ended its goal on: the
    harvest there begins from a state at least that new."""

    report: StopReport
    settled_sim_s: float | None = None


@dataclass
class Clients:
    navigate: ActionClient
    harvest: ActionClient


class Mission:
    """The moves of one mission goal, with the clients and the robot they go through."""

    def __init__(self, node: Node, config: ControlConfig, clients: Clients, robot: Robot,
                 goal: ServerGoal, stops: list[Stop], flights: Flights,
                 system: MissionGoal | None = None) -> None:
        """`system`: the mission's goal where `goal`'s is a resume (the journal's)."""
        self._node, self._config, self._clients, self._robot = node, config, clients, robot
        self._goal, self.stops, self._flights = goal, stops, flights
        self._system = (system or goal.goal).system
        self._drives = self._resend_drives()
        self._harvests = self._resend_harvests()

    @property
    def canceled(self) -> bool:
        return self._goal.cancel_requested.is_set()

    def result(self, goal: MissionGoal, stops: list[StopReport], sim_s: float,
               wall_s: float) -> MissionResult:
        harvesting = goal.kind == "harvest"
        return MissionResult(kind=goal.kind, system=goal.system if harvesting else None,
                             stops=stops, sim_seconds=sim_s, wall_seconds=wall_s)

    # --- the stop
    def arrive(self, index: int, stop: Stop, look: bool) -> Arrival:
        """Drive to the stop and judge it by the pose the drive ended on; at a tour's stop,
        also look."""
        started = self._robot.sim_time()
        log.info("stop %d/%d: %s at %s",  # pragma: no mutate
                 index + 1, len(self.stops), stop.tree_id, stop.target)  # pragma: no mutate
        drive = self._drive(index, stop)
        pose = self._robot.pose_after(drive.settled_sim_s)
        position_error, yaw_error = stop_errors(pose, stop.target)
        reached = (drive.status is GoalStatus.SUCCEEDED
                   and position_error <= self._config.accept_position_error_m
                   and yaw_error <= self._config.accept_yaw_error_deg)
        looking = self._robot.sim_time()
        seen = self._look() if look and reached and self._config.look_at_stops else None
        # the look's sim time is the detector's: the base stands still while it answers
        waited = drive.compute_s + self._robot.sim_time() - looking
        report = StopReport(tree_id=stop.tree_id, target=stop.target, side=stop.side,
                            reached=reached, position_error_m=round(position_error, 4),
                            yaw_error_deg=round(yaw_error, 3),
                            sim_seconds=round(self._robot.sim_time() - started, 3),
                            compute_seconds=round(max(waited, 0.0), 3),
                            fruits_perceived=seen, reason=drive.reason, code=drive.code)
        return Arrival(report, drive.settled_sim_s)

    def _look(self) -> int | None:
        """How many fruits the fruit service sees of this tree (it forgets the last one's);
        the image and its detections go to the recording."""
        try:
            reply = self._node.request(self._node.keys.fruits, FruitQuery(forget=True),
                                       FruitList, timeout=LOOK_TIMEOUT_S)
        except RequestError as exc:
            log.warning("no fruits perceived: %s", exc)  # pragma: no mutate
            return None
        return len(reply.fruits)

    def _drive(self, index: int, stop: Stop) -> Drive:
        def relay(feedback: NavigateFeedback) -> None:
            self._goal.publish_feedback(MissionFeedback(
                stop_index=index, stop_count=len(self.stops), tree_id=stop.tree_id,
                phase=feedback.phase, pose=feedback.pose,
                distance_remaining_m=feedback.distance_remaining_m))

        return send_until_done(self._drives, lambda _: self._drive_once(stop, relay),
                               self._fleet(self._clients.navigate),
                               lambda text: log.warning("stop %s: %s",  # pragma: no mutate
                                                        stop.tree_id, text))  # pragma: no mutate

    def _drive_once(self, stop: Stop, relay) -> Drive:
        request = NavigateGoal(
            target=stop.target,
            position_tolerance_m=self._config.stop_position_tolerance_m,
            yaw_tolerance_rad=math.radians(self._config.stop_yaw_tolerance_deg))
        try:
            handle = self._clients.navigate.send_goal(request, relay)
        except GoalRejected as exc:
            return Drive(GoalStatus.ABORTED, f"navigation rejected the goal: {exc}", exc.code)
        if not self._wait(handle, self._config.navigate_timeout_s):
            if self.canceled:
                return Drive(GoalStatus.CANCELED, "mission canceled")
            return Drive(GoalStatus.CANCELED, "navigation timed out", FailureCode.TIMEOUT)
        result = handle.result(timeout=DRIVE_RESULT_WAIT_S)
        if result.result is None:
            return Drive(result.status, result.reason, result.code)
        return Drive(result.status, result.reason, result.code, result.result.sim_time,
                     result.result.compute_seconds)

    # --- the harvest
    def harvest(self, arrival: Arrival, new_tree: bool, fruit_ids: list[str] | None = None,
                views: list[int] | None = None) -> StopReport:
        """Ask the harvest service to pick here; the stop's report with its outcomes. One that
        met a restart is sent again as a retry: perceiving afresh, since the restarted harvest
        knows nothing of what it tried and what is in the bin is no longer on the tree."""
        report = arrival.report

        def send(attempt: int) -> StopReport:
            return self._harvest_once(report, HarvestGoal(
                system=self._system, tree_id=report.tree_id, fruit_ids=fruit_ids,
                new_tree=new_tree, retry=attempt > 0, views=views,
                base_after_sim_s=arrival.settled_sim_s))

        return send_until_done(self._harvests, send, self._fleet(self._clients.harvest),
                               lambda text: log.warning("%s: %s",  # pragma: no mutate
                                                        report.tree_id, text))  # pragma: no mutate

    def _harvest_once(self, report: StopReport, request: HarvestGoal) -> StopReport:
        handle = self._adopted(request)
        if handle is None:
            try:
                handle = self._clients.harvest.send_goal(request)
            except GoalRejected as exc:
                return report.model_copy(update={"reason": f"harvest refused: {exc}",
                                                 "code": exc.code, "harvest_failed": True})
        self._flights.sent(InFlight(goal_id=handle.goal_id, goal=request, report=report))
        try:
            return self._harvest_result(report, handle)
        finally:
            self._flights.sent(None)

    def _adopted(self, request: HarvestGoal) -> ClientGoal | None:
        """The harvest goal a resumed mission found in flight, where it is this one: followed
        (or its result taken) instead of sending this one."""
        pending = self._flights.pending
        if pending is None or not same_harvest(pending.goal, request):
            return None
        return self._adopt(pending)

    def adopt_in_flight(self) -> list[StopReport]:
        """A resumed mission's harvest goal in flight at a station, ended or followed to its
        end: its report. (One at a tree's own stop is adopted when the stop is redone.)"""
        pending = self._flights.pending
        if pending is None or not pending.report.station:
            return []
        handle = self._adopt(pending)
        try:
            return [self._harvest_result(pending.report, handle)]
        finally:
            self._flights.sent(None)

    def _adopt(self, pending: InFlight) -> ClientGoal:
        self._flights.pending = None  # adopted once
        log.info("%s: adopting the harvest goal %s the last executor sent",  # pragma: no mutate
                 pending.goal.tree_id, pending.goal_id)  # pragma: no mutate
        return self._clients.harvest.adopt(pending.goal_id)

    def _harvest_result(self, report: StopReport, handle: ClientGoal) -> StopReport:
        self._wait(handle, self._config.harvest_timeout_s)
        try:
            result = handle.result(timeout=RESULT_WAIT_S)
        except TimeoutError:
            return report.model_copy(update={"reason": "the harvest did not end",
                                             "code": FailureCode.TIMEOUT, "harvest_failed": True})
        if result.result is None:
            return report.model_copy(update={
                "reason": f"harvest {result.status.value}: {result.reason}", "code": result.code,
                "harvest_failed": not self.canceled})  # the mission's cancel: not a fault
        outcomes = result.result.outcomes
        return report.model_copy(update={
            "outcomes": outcomes, "harvest_seconds": result.result.sim_seconds,
            "compute_seconds": round(report.compute_seconds + result.result.compute_seconds, 3),
            "fruits_perceived": len(outcomes)})

    def _wait(self, handle: ClientGoal, timeout_s: float) -> bool:
        """Until the goal ends (True), or the mission is canceled or `timeout_s` of wall time
        passed: the goal canceled then (False)."""
        deadline = time.monotonic() + timeout_s
        while not handle.wait(POLL_S):
            if self.canceled or time.monotonic() > deadline:
                _cancel_quietly(handle)
                return False
        return True

    # --- stations
    def stations(self, index: int, nominal: StopReport, keep_lane: bool) -> list[StopReport]:
        """irm: the fruits ruled out from a stop (by the map, or for want of a grasp among the
        trees), from stations planned by inverse reachability (a station whose footprint is
        blocked is never proposed); kept to the stop's lane where `keep_lane`, and from a view
        station always."""
        left = [o for o in nominal.outcomes if o.outcome == "skipped"
                and o.skip in (SkipReason.BELOW_THRESHOLD, SkipReason.NO_GRASP)]
        if not left or self.canceled:
            return []
        facing = nominal.target.yaw if keep_lane or nominal.station else None
        request = StationRequest(fruits=[PlanFruit(id=o.fruit_id, position_map=o.position_map)
                                         for o in left], facing_yaw=facing)
        try:
            plan = self._node.request(self._node.keys.stations, request, StationPlan,
                                      timeout=self._config.harvest_timeout_s)
        except RequestError as exc:
            log.warning("%s: no stations: %s", nominal.tree_id, exc)  # pragma: no mutate
            return []
        reports = []
        for station in plan.stations:
            if self.canceled:
                break
            arrival = self._arrive_at_station(index, Stop(nominal.tree_id, station.pose,
                                                          nominal.side))
            reports.append(self.harvest(arrival, new_tree=False, fruit_ids=station.fruit_ids)
                           if arrival.report.reached else arrival.report)
        return reports

    def _arrive_at_station(self, index: int, stop: Stop) -> Arrival:
        arrival = self.arrive(index, stop, look=False)
        return Arrival(arrival.report.model_copy(update={"station": True}),
                       arrival.settled_sim_s)

    def view_stations(self, stop: Stop) -> tuple[list[ViewStation], list[ViewStation]]:
        """Where to look from for what this stop's views did not see: the stations in this
        lane, and those in the other."""
        try:
            plan = self._node.request(self._node.keys.view_stations,
                                      ViewStationRequest(tree_id=stop.tree_id), ViewStationPlan,
                                      timeout=self._config.harvest_timeout_s)
        except RequestError as exc:
            log.warning("%s: no view stations: %s", stop.tree_id, exc)  # pragma: no mutate
            return [], []
        log.info("%s: %d unseen canopy voxels; view stations %s",  # pragma: no mutate
                 stop.tree_id, plan.unseen_voxels,  # pragma: no mutate
                 [(round(s.gain_voxels), s.views) for s in plan.stations])  # pragma: no mutate
        same = [math.cos(s.pose.yaw - stop.target.yaw) > 0 for s in plan.stations]
        return ([s for s, here in zip(plan.stations, same, strict=True) if here],
                [s for s, here in zip(plan.stations, same, strict=True) if not here])

    def harvest_view(self, index: int, stop: Stop, station: ViewStation,
                     far: bool) -> list[StopReport]:
        """Drive to a view station, look from its views, harvest what is then in reach, and
        plan stations for what is seen but not; from the other lane the fruits are perceived
        anew (the ones from this lane were of the tree visited last)."""
        side = "far" if far else stop.side
        arrival = self._arrive_at_station(index, Stop(stop.tree_id, station.pose, side))
        if not arrival.report.reached:
            return [arrival.report]
        report = self.harvest(arrival, new_tree=far, views=station.views)
        return [report, *self.stations(index, report, keep_lane=True)]

    def canopy(self, query: CanopyQuery) -> None:
        """Ask perception's canopy record (a reset at a new mission: it starts empty)."""
        try:
            self._node.request(self._node.keys.canopy, query, CanopyReport,
                               timeout=self._config.harvest_timeout_s)
        except RequestError as exc:
            log.warning("the canopy record did not answer: %s", exc)  # pragma: no mutate

    # --- sending again
    def _fleet(self, client: ActionClient) -> Fleet:
        return Fleet(wait_alive=self._robot.wait_alive,
                     cancel_orphan=lambda: _cancel_orphan(client),
                     canceled=self._goal.cancel_requested)

    def _resend_drives(self) -> Resend[Drive]:
        """A stop's goal, sent again when navigation or the simulator restarted under it."""
        timeout = self._config.service_return_timeout_s
        return Resend(
            what="the goal", retries=self._config.navigate_retries, restarted=met_a_restart,
            code=lambda d: d.code, reason=lambda d: d.reason, services=REQUIRED_SERVICES,
            gone=lambda d, service: d._replace(
                reason=f"{d.reason}; {service} did not come back within {timeout:g} s"),
            canceled=lambda _: Drive(GoalStatus.CANCELED, "mission canceled"))

    def _resend_harvests(self) -> Resend[StopReport]:
        """A stop's harvest, sent again when the harvest service, perception or the simulator
        restarted under it."""
        timeout = self._config.service_return_timeout_s
        return Resend(
            what="the harvest", retries=self._config.harvest_retries,
            restarted=lambda r: harvest_met_a_restart(r.code), code=lambda r: r.code,
            reason=lambda r: r.reason, services=("sim", *HARVESTERS),
            gone=lambda r, service: r.model_copy(update={
                "reason": f"{r.reason}; {service} did not come back within {timeout:g} s"}),
            canceled=lambda r: r)


def same_harvest(a: HarvestGoal, b: HarvestGoal) -> bool:
    """Whether two harvest goals ask the same of the same tree (sent again or not)."""
    keep = {"system", "tree_id", "fruit_ids", "views", "new_tree"}
    return a.model_dump(include=keep) == b.model_dump(include=keep)


def _cancel_orphan(client: ActionClient) -> None:
    """Cancel the goal a crashed executor left running on `client`'s server, and give it a
    moment to stop."""
    try:
        client.cancel_active()
    except RequestError as exc:
        log.warning("could not cancel the orphaned goal: %s", exc)  # pragma: no mutate
    time.sleep(SETTLE_S)


def _cancel_quietly(handle: ClientGoal) -> None:
    """Cancel, and give it a moment; a navigation that is gone cannot be canceled, nor need be."""
    try:
        handle.cancel()
    except RequestError as exc:
        log.warning("cancel not delivered: %s", exc)  # pragma: no mutate
    handle.wait(CANCEL_WAIT_S)
