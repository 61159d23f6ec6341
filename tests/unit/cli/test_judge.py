"""The judged report's two clocks: the robot's own time and the planners', summing to the
mission time."""

from __future__ import annotations

from cli.judge import judged_report
from evaluation.fruit_truth import MissionTruth
from tests.unit.evaluation.test_harvest_report import AFTER_TRUTH, BEFORE, MISSION


def test_the_robots_time_is_the_mission_time_less_the_planners() -> None:
    report = judged_report({}, MISSION, MissionTruth(BEFORE, AFTER_TRUTH, []))
    # stops of 30 + 20, 10 + 5, 25 + 15 s; the planners' 3, 1 and 2.5 of them
    assert (report["mission_seconds"], report["compute_seconds"]) == (105.0, 6.5)
    assert report["robot_seconds"] == 98.5
    assert "sim_seconds" not in report
