"""`orchard run` on a fleet whose simulator has no evaluation channel (a robot in an orchard):
the mission finishes with the robot's own report and no wait for a truth that never comes;
`--judge` is what asks for the simulator's truth, and says so in its report's absence too."""

from __future__ import annotations

import time

import pytest

from fabric.action import ActionServer
from schemas.geometry import Pose2D, Vector3
from schemas.harvest import FruitOutcome
from schemas.mission import MissionFeedback, MissionGoal, MissionResult, StopReport
from tests.e2e.conftest import last_json, orchard
from tests.integration.probes import wait_for_queryable

pytestmark = pytest.mark.integration
ROBOT = "test"  # make_node's


def _outcome(fruit: str, outcome: str) -> FruitOutcome:
    return FruitOutcome(fruit_id=fruit, outcome=outcome, position_map=Vector3(x=0, y=0, z=1))


def _executor(make_node) -> list[MissionGoal]:
    """A mission executor that harvests at once: two picked, one failed, one skipped."""
    node, goals = make_node("control"), []

    def execute(goal) -> MissionResult:
        goals.append(goal.goal)
        stop = StopReport(tree_id="tree1", target=Pose2D(x=0, y=0, yaw=0), reached=True,
                          position_error_m=0.01, yaw_error_deg=0.5, sim_seconds=4.0,
                          outcomes=[_outcome("a", "harvested"), _outcome("b", "harvested"),
                                    _outcome("c", "failed"), _outcome("d", "skipped")])
        return MissionResult(kind="harvest", system="rm", stops=[stop], sim_seconds=9.0,
                             wall_seconds=0.5)

    ActionServer(node, node.keys.mission, MissionGoal, MissionFeedback, MissionResult, execute)
    wait_for_queryable(make_node("probe"), node.keys.mission.send_goal)
    return goals


def _run(endpoint: str, tmp_path, *extra: str):
    started = time.monotonic()
    run = orchard("run", "--system", "rm", "--trees", "tree1", "--endpoint", endpoint,
                  "--robot", ROBOT, "--run-dir", str(tmp_path / "run"), "--json", *extra,
                  cwd=tmp_path, timeout=60)
    return run, time.monotonic() - started


def test_a_run_without_the_judge_reports_what_the_robot_believes_at_once(
        zenoh_endpoint, make_node, tmp_path) -> None:
    goals = _executor(make_node)
    run, took_s = _run(zenoh_endpoint, tmp_path)
    assert run.returncode == 0, run.stderr[-2000:]
    report = last_json(run.stdout)
    assert goals[0].system == "rm" and goals[0].tree_ids == ["tree1"]
    assert (report["believed_harvested"], report["believed_attempts"]) == (2, 3)
    assert "harvested" not in report and "success_rate" not in report  # no truth, no judge
    # the judge waits up to 5 s for a first truth; without it nothing waits for one
    judged, judged_s = _run(zenoh_endpoint, tmp_path, "--judge")
    assert judged.returncode == 0 and "harvested" not in last_json(judged.stdout)
    assert took_s < judged_s - 3.0, (took_s, judged_s)
