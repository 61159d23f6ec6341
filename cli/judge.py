"""The judge of a mission in simulation: the fruits' truth before and after it (the simulator's
evaluation channel) and the grasp oracle make the report's harvested, success, precision and
recall_vs_oracle; the robot's contacts on the same channel, its collisions and foliage
contacts; the base's true pose there, the localisation error over the mission. Attached only
where that channel exists: `orchard demo`, which starts the simulator, and `orchard run
--judge`. A robot in an orchard has no such channel, and `orchard run` there
reports what the robot itself believes, without waiting for one."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from evaluation.contact_events import watch_contacts
from evaluation.fruit_truth import FruitTruthWatch, MissionTruth, load_fruits, save_fruits
from evaluation.localisation_error import watch_localisation
from fabric.node import Node
from schemas.mission import MissionGoal, MissionResult
from schemas.world import World

TRUTH_BEFORE_FILE = "mission-truth-before.json"  # the fruits at a mission's start


class Judge:
    """Watches the fruits' truth on the CLI's session from before the goal goes (cli/
    mission_client.py's `Watch`). The truth before is kept in `run_dir`, so a resumed mission is
    judged from its start."""

    def __init__(self, node: Node, run_dir: Path | None) -> None:
        self._truth = FruitTruthWatch(node)
        self._contacts = watch_contacts(node)
        self._localisation = watch_localisation(node)
        self._path = None if run_dir is None else Path(run_dir) / TRUTH_BEFORE_FILE
        self._before = None

    def started(self, goal: MissionGoal) -> None:
        self._localisation.restart()
        # the first message the watch hears, within a second of sim time (1 Hz), long before
        # the mission's first grasp (it drives and looks first): the mission need not wait
        if goal.resume and self._path is not None and self._path.exists():
            self._before = load_fruits(self._path)
            return
        self._before = self._truth.first()
        if self._path is not None and self._before is not None:
            save_fruits(self._path, self._before)

    def ended(self, result: MissionResult) -> MissionTruth | None:
        if self._before is None or result.kind != "harvest":
            return None
        after = self._truth.after(time.monotonic())
        if not after:
            return None
        return MissionTruth(self._before, after, self._contacts.events(),
                            self._localisation.figures())


def judging(run_dir: Path | None) -> Callable[[Node], Judge]:
    return lambda node: Judge(node, run_dir)


def judged_report(report: dict, result: MissionResult, truth: MissionTruth | None,
                  world: World | None = None,
                  oracle: Callable[[str], set[str]] | None = None) -> dict:
    """The robot's report with the judge's figures added (a harvest with its truth);
    `oracle`: `world`'s grasp oracle where it is being worked out already."""
    if result.kind != "harvest" or truth is None:
        return report
    # the pick's IK loads only for a harvest's report
    from evaluation.harvest_report import grasp_oracle, harvest_report

    if oracle is None and world is not None:
        oracle = grasp_oracle(world)
    judged = harvest_report(result, truth.before, truth.after, oracle, truth.contacts)
    report = report | {k: v for k, v in judged.items() if k != "sim_seconds"}
    report["mission_seconds"] = judged["sim_seconds"]
    report["localisation"] = truth.localisation
    # the paper's mission time is the robot's: what it spent moving, sensing and holding
    report["robot_seconds"] = round(judged["sim_seconds"] - judged["compute_seconds"], 2)
    return report
