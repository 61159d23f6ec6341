"""The mission executor: runs a mission goal as an action, part by part (its system's strategy,
strategy.py), each part's moves through the other services (mission.py), each part journaled
(journal.py) so a mission its executor did not outlive can be resumed."""

from __future__ import annotations

import logging
import threading
from pathlib import Path

from fabric.action import ActionClient, ActionServer, ServerGoal
from fabric.node import Node
from schemas.geometry import Pose2D
from schemas.harvest import HarvestFeedback, HarvestGoal, HarvestResult
from schemas.mission import MissionFeedback, MissionGoal, MissionResult
from schemas.navigation import NavigateFeedback, NavigateGoal, NavigateResult
from schemas.sim import BaseState, Clock
from schemas.world import load_world
from services.control.config import ControlConfig
from services.control.journal import Journal, Ledger, read_journal
from services.control.mission import HARVESTERS, REQUIRED_SERVICES, Clients, Mission
from services.control.strategy import strategy_for
from services.control.tour import plan_tour

log = logging.getLogger(__name__)

LIVELINESS_GRACE_S = 1.0  # how long a goal waits for a service's token before it is refused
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
        self._posed = threading.Event()
        self._sim_time = 0.0
        self._base_states = node.subscribe(node.keys.base_state, BaseState, self._on_base_state)
        self._clock = node.subscribe(node.keys.clock, Clock, self._on_clock)
        self._clients = Clients(
            navigate=ActionClient(node, node.keys.navigate, NavigateGoal, NavigateFeedback,
                                  NavigateResult),
            harvest=ActionClient(node, node.keys.harvest, HarvestGoal, HarvestFeedback,
                                 HarvestResult))
        self._alive: set[str] = set()
        self._alive_changed = threading.Condition(self._lock)
        self._liveliness = node.watch_liveliness(node.keys.alive_any, self._on_liveliness)
        self._mission = ActionServer(node, node.keys.mission, MissionGoal, MissionFeedback,
                                     MissionResult, self._execute, validate=self._validate)

    def run(self) -> None:
        # ready once the base's pose is known (the simulator, starting beside control, sends it
        # at 25 Hz of sim time: at 1x while idle that is 40 ms of wall time), so a mission sent
        # the moment control is up is not refused for want of it
        if not self._posed.wait(POSE_WAIT_S):
            log.warning("no base state within %.0f s: ready without one",  # pragma: no mutate
                        POSE_WAIT_S)  # pragma: no mutate
        self._node.announce()
        self._node.shutdown.wait()

    def _on_liveliness(self, key: str, alive: bool) -> None:
        service = key.split("/")[-2]
        with self._alive_changed:
            (self._alive.add if alive else self._alive.discard)(service)
            self._alive_changed.notify_all()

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
        """The mission's parts not yet done (a resumed one's journal says which), each
        journaled once done, then its result."""
        journal = (self._read_journal() if goal.goal.resume else None) or Journal(goal=goal.goal)
        path = self._config.journal_path
        ledger = Ledger(journal, None if path is None else Path(path), self.sim_time)
        stops = plan_tour(self._world, journal.goal.tree_ids, journal.goal.sides)
        mission = Mission(self._node, self._config, self._clients, self, goal, stops, ledger,
                          journal.goal)
        strategy = strategy_for(journal.goal)
        strategy.begin(mission, ledger.done)
        ledger.reports += mission.adopt_in_flight()
        ledger.record(None)  # a crash from here on leaves a mission to resume
        for part in strategy.parts(mission, ledger.done):
            if mission.canceled:
                break
            ledger.reports += part.run()
            ledger.record(None if mission.canceled else part.name)
        strategy.end(mission)
        ledger.record(None, finished=not mission.canceled)
        return mission.result(journal.goal, ledger.reports, ledger.journal.sim_seconds,
                              ledger.journal.wall_seconds)

    # --- what the missions know of the robot and the fleet (mission.Robot)
    def sim_time(self) -> float:
        with self._lock:
            return self._sim_time

    def pose_after(self, sim_s: float | None) -> Pose2D:
        """The base's pose from a state at least `sim_s` new (the newest where None), waited
        for a moment; the newest there is where it does not come."""
        with self._lock:
            if sim_s is not None and not self._pose_changed.wait_for(
                    lambda: self._pose_time >= sim_s, SETTLED_WAIT_S):
                log.warning("no base state from sim time %.2f s within %g s: "  # pragma: no mutate
                            "judging the stop by the one from %.2f s",  # pragma: no mutate
                            sim_s, SETTLED_WAIT_S, self._pose_time)  # pragma: no mutate
            assert self._pose is not None  # the goal was validated only once a pose had come
            return self._pose

    def wait_alive(self, service: str) -> bool:
        """Whether `service`'s liveliness token is (or comes back) within the configured wait."""
        with self._alive_changed:
            return self._alive_changed.wait_for(lambda: service in self._alive,
                                                self._config.service_return_timeout_s)
