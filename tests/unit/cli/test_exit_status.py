"""The run's exit status tells the truth: a reached stop whose harvest a fault left undone is
named in the report (`stops_failed`, with its code) and makes the run exit 1; a station the base
could not get to is a skipped fruit, as in the paper."""

from __future__ import annotations

import argparse

from rich.console import Console

from cli.fleet import _finish
from cli.mission_client import tour_report
from schemas.failure import FailureCode
from schemas.geometry import Pose2D
from schemas.mission import MissionResult, StopReport


def _stop(**fields) -> StopReport:
    return StopReport(**{"tree_id": "tree1", "target": Pose2D(x=0.0, y=0.0, yaw=0.0),
                         "reached": True, "position_error_m": 0.01, "yaw_error_deg": 0.5,
                         "sim_seconds": 5.0} | fields)


def _exit(stops: list[StopReport]) -> tuple[int, dict]:
    report = tour_report(MissionResult(kind="tour", stops=stops, sim_seconds=10.0,
                                       wall_seconds=2.0))
    return _finish(argparse.Namespace(json=True), Console(quiet=True), report), report


def test_every_stop_done_exits_0() -> None:
    status, report = _exit([_stop(), _stop(station=True, reached=False)])
    assert status == 0 and report["stops_failed"] == []


def test_a_harvest_a_fault_left_undone_is_named_and_exits_1() -> None:
    lost = _stop(harvest_failed=True, code=FailureCode.SERVER_LOST,
                 reason="harvest aborted: lost the action server: harvest stopped")
    status, report = _exit([_stop(), lost])
    assert status == 1
    assert report["stops_failed"] == [{"stop": 2, "tree_id": "tree1", "side": "lane",
                                       "station": False, "reason": lost.reason,
                                       "code": "server_lost"}]
