"""The mission client: send a mission goal to the fleet's executor, follow it (Ctrl-C or SIGTERM
cancels it), cancel one started elsewhere, and the robot's own report of it. What the judge adds
in simulation is cli/judge.py's, attached by the command where the evaluation channel exists."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Protocol

from rich.console import Console

from cli.display import TourDisplay, report_table
from cli.errors import FleetError
from cli.lifecycle import JOURNAL_FILE
from fabric.action import ActionClient, GoalRejected
from fabric.credentials import Credentials
from fabric.node import Node, RequestError
from fabric.session import ConnectError, open_client
from schemas.action import GoalStatus
from schemas.failure import FailureCode
from schemas.mission import MissionFeedback, MissionGoal, MissionResult
from services.control.journal import read_journal


class Watch(Protocol):
    """Something that watches a mission from its start to its end (the judge, in simulation)."""

    def started(self, goal: MissionGoal) -> None: ...

    def ended(self, result: MissionResult) -> object: ...


@contextmanager
def cli_node(endpoint: str, robot: str, credentials: Credentials | None) -> Iterator[Node]:
    """A session of the CLI's own on the fleet's router, closed on leaving."""
    try:
        transport = open_client([endpoint], credentials)
    except ConnectError as exc:
        raise FleetError(str(exc)) from exc
    node = Node("cli", robot, transport)
    try:
        if not transport.wait_for_router(timeout=5.0):
            raise FleetError(f"no fleet on {endpoint}: start one with `orchard up`")
        yield node
    finally:
        node.close()
        transport.close()


def mission(endpoint: str, robot: str, goal: MissionGoal, console: Console,
            credentials: Credentials | None = None,
            watch: Callable[[Node], Watch] | None = None) -> tuple[MissionResult, bool, object]:
    """Send the mission to the executor and follow it; Ctrl-C or SIGTERM cancels it. Returns
    the result, whether it was canceled (its result then ends early), and what `watch` (made
    on the CLI's session before the goal goes) made of the mission; None without one."""
    with cli_node(endpoint, robot, credentials) as node:
        watching = watch(node) if watch is not None else None
        client = ActionClient(node, node.keys.mission, MissionGoal, MissionFeedback,
                              MissionResult)
        with TourDisplay(console) as display:
            handle = _send_with_retry(client, goal, display.update)
            if watching is not None:
                watching.started(goal)
            outcome = _follow(handle)
        if outcome.result is None:
            raise FleetError(f"mission {outcome.status.value}: {outcome.reason}")
        console.print(report_table(outcome.result))
        seen = watching.ended(outcome.result) if watching is not None else None
        return outcome.result, outcome.status is GoalStatus.CANCELED, seen


def cancel_mission(endpoint: str, robot: str, credentials: Credentials | None) -> str:
    """Cancel the mission the fleet is running, whoever started it; returns its goal id."""
    with cli_node(endpoint, robot, credentials) as node:
        client = ActionClient(node, node.keys.mission, MissionGoal, MissionFeedback,
                              MissionResult)
        try:
            response = client.cancel_active()
        except RequestError as exc:
            raise FleetError(f"the mission executor did not answer: {exc}") from exc
    if not response.accepted:
        raise FleetError(f"nothing to cancel: {response.reason}")
    return response.goal_id


def _send_with_retry(client: ActionClient, goal: MissionGoal, on_feedback, tries: int = 20):
    """The mission executor may still be joining the fabric: retry only a missing reply."""
    for attempt in range(tries):
        try:
            return client.send_goal(goal, on_feedback, timeout=2.0)
        except GoalRejected as exc:
            if exc.code is not FailureCode.NO_REPLY or attempt == tries - 1:
                raise FleetError(f"the mission was not accepted: {exc}") from exc
            time.sleep(0.25)
    raise AssertionError("unreachable")


def _follow(handle):
    interrupted = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: interrupted.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        while not handle.wait(0.2):
            if interrupted.is_set():
                interrupted.clear()
                try:
                    handle.cancel()
                except RequestError as exc:
                    raise FleetError(f"could not cancel the mission: {exc}") from exc
        return handle.result(timeout=5.0)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def tour_report(result: MissionResult, canceled: bool = False) -> dict:
    """The robot's own report of a mission: its stops, and for a harvest what it believes it
    did (the judge's figures, from the truth, are added where there is one)."""
    report = {
        "kind": result.kind, "system": result.system,
        "stops": [s.model_dump(mode="json") for s in result.stops],
        "reached": sum(s.reached for s in result.stops),
        # a reached stop whose harvest a fault left undone: the run did not do its work
        "stops_failed": [{"stop": i + 1, "tree_id": s.tree_id, "side": s.side,
                          "station": s.station, "reason": s.reason,
                          "code": None if s.code is None else s.code.value}
                         for i, s in enumerate(result.stops) if s.harvest_failed],
        "canceled": canceled,
        "sim_seconds": result.sim_seconds,
        "wall_seconds": result.wall_seconds,
    }
    if result.kind == "harvest":
        outcomes = [o for s in result.stops for o in s.outcomes]
        report["believed_harvested"] = sum(o.outcome == "harvested" for o in outcomes)
        report["believed_attempts"] = sum(o.outcome != "skipped" for o in outcomes)
    return report


def resume_hint(run_dir: Path) -> str:
    """What is left of a mission whose executor went away, and how to go on with it."""
    try:
        journal = read_journal(run_dir / JOURNAL_FILE)
    except ValueError:
        return ""
    if journal is None or journal.finished:
        return ""
    done = ", ".join(journal.done) or "none yet"
    return (f"\nthe mission's journal has the parts of the tour done ({done}); "
            "`orchard run --resume` goes on from there")
