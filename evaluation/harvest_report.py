"""A harvest run's report, judged by the simulator's truth (its evaluation channel, read by the
CLI alone) against what the robot decided and believed.

- `fruits`: in the world; `harvested`: in the bin at the end, as the simulator says;
- `detected`: true fruits that some perceived fruit lies within MATCH_M of;
- `attempts`: picks tried; `failed_attempts`: those whose fruit is not in the bin;
- `success_rate` = harvested / fruits, `error_rate` = failed_attempts / fruits;
- `precision` of the decision to attempt: attempts that harvested their fruit / attempts;
  `recall_vs_oracle`: of the fruits that could actually be harvested from their tree's nominal stop,
  the share harvested from there (not from a station or the far lane). "Could": a
  collision-free grasp of its true centre exists from the stop the robot reached (the pick's
  own IK and collision model, on the truth); `oracle_positives` and `oracle_harvested` are its
  counts (what the experiment's tables pool over worlds);
- `hi_outcome_spearman`: the rank correlation of each attempted fruit's HI and its outcome;
- `dropped`: fruits on the ground at the end, whatever put them there: knocked off a tree by the
  robot (a link pushed it more than 2 cm from where it hangs) or released by the gripper away
  from the bin; per tree too;
- with the robot's contacts (`evaluation/contact_events.py`, the simulator's evaluation channel):
  `collisions`, the contact events of a robot link with wood (trunks, branches), a post or a
  crate; `foliage_contacts`, those with leaves; `fruit_contacts`, those with fruits on the
  trees; `contacts`, every event (link, body, kind, first and last sim time, deepest
  penetration). Without them (no channel) the first three are None and `contacts` empty;
- `decisions`: every fruit the robot decided on, stop by stop, with its map indices (RI, MI,
  HI, CRS) where it stood, whether it was attempted, the true fruit it was and whether that
  ended in the bin, and the mission seconds it cost: what the experiments' Tables 1 and 2
  classify (`evaluation/experiment/`);
- `sim_seconds` (the CLI's `mission_seconds`): the stops' seconds and their harvests';
  `compute_seconds` of it the robot stood waiting for a planner (navigation's path, the stop's
  look, the harvest's planning); the CLI's `robot_seconds` is the rest, the robot's own time.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable

import numpy as np

from evaluation.contact_events import ContactEvent, contact_figures
from fabric.service import lowest_priority_for_this_thread
from schemas.harvest import FruitOutcome
from schemas.mission import MissionResult
from schemas.sim import FruitTruth

MATCH_M = 0.05
PAPER_TABLE_3 = {  # section 5.4, Table 3
    "basic": {"success_rate": 0.66, "sim_seconds": 596.06},
    "rm": {"success_rate": 0.58, "sim_seconds": 413.65},
    "irm": {"success_rate": 0.90, "sim_seconds": None},
}


def harvest_report(result: MissionResult, before: list[FruitTruth], after: list[FruitTruth],
                   feasible: Callable[[str], set[str]] | None = None,
                   contacts: list[ContactEvent] | None = None) -> dict:
    """The report of `result` from the fruits' truth before the mission (where they hung) and
    after it (where they ended); `feasible(tree_id)` gives the true fruits of a tree that could
    be harvested from its nominal stop (None: recall_vs_oracle not computed); `contacts`, the
    robot's contact events (None: not heard)."""
    ended = {f.id: f.state for f in after}
    truth = [f.model_copy(update={"state": ended.get(f.id, f.state)}) for f in before]
    report = _figures(result, truth, None, feasible)
    report |= (contact_figures(contacts) if contacts is not None else
               {"collisions": None, "foliage_contacts": None, "fruit_contacts": None,
                "contacts": []})
    trees = sorted({f.tree_id for f in truth})
    report["per_tree"] = {tree: _figures(result, truth, tree, feasible) for tree in trees}
    report["decisions"] = _decisions(result, truth)
    report["paper"] = PAPER_TABLE_3.get(result.system or "", {})
    return report


def _figures(result: MissionResult, truth: list[FruitTruth], tree: str | None,
             feasible: Callable[[str], set[str]] | None) -> dict:
    fruits = [f for f in truth if tree is None or f.tree_id == tree]
    positions = np.array([[f.position.x, f.position.y, f.position.z] for f in fruits])
    in_bin = {f.id for f in fruits if f.state == "harvested"}
    stops = [s for s in result.stops if tree is None or s.tree_id == tree]
    seen: set[str] = set()
    attempts: list[tuple[FruitOutcome, str | None, bool]] = []  # outcome, true fruit, nominal
    for stop in stops:
        for o in stop.outcomes:
            match = _match(o, fruits, positions)
            if match is not None:
                seen.add(match)
            if o.outcome != "skipped":
                attempts.append((o, match, _nominal(stop)))
    succeeded = [a for a in attempts if a[1] in in_bin]
    count = max(len(fruits), 1)
    figures = {
        "fruits": len(fruits), "detected": len(seen), "attempts": len(attempts),
        "harvested": len(in_bin), "failed_attempts": len(attempts) - len(succeeded),
        "dropped": sum(f.state == "dropped" for f in fruits),
        "success_rate": round(len(in_bin) / count, 4),
        "error_rate": round((len(attempts) - len(succeeded)) / count, 4),
        "precision": round(len(succeeded) / len(attempts), 4) if attempts else None,
        **_recall_vs_oracle(stops, attempts, in_bin, feasible),
        "hi_outcome_spearman": _spearman(attempts, in_bin),
        "sim_seconds": round(sum(s.sim_seconds + s.harvest_seconds for s in stops), 2),
        "compute_seconds": round(sum(s.compute_seconds for s in stops), 2),
    }
    return figures


def _decisions(result: MissionResult, truth: list[FruitTruth]) -> list[dict]:
    positions = np.array([[f.position.x, f.position.y, f.position.z] for f in truth])
    in_bin = {f.id for f in truth if f.state == "harvested"}
    rows = []
    for index, stop in enumerate(result.stops):
        for o in stop.outcomes:
            match = _match(o, truth, positions)
            rows.append({
                "stop": index + 1, "tree_id": stop.tree_id, "side": stop.side,
                "station": stop.station, "fruit_id": o.fruit_id, "attempted":
                o.outcome != "skipped", "outcome": o.outcome,
                "code": None if o.code is None else o.code.value,
                "skip": None if o.skip is None else o.skip.value, "true_fruit": match,
                "in_bin": match in in_bin, "ri": o.ri, "mi": o.mi, "hi": o.hi, "crs": o.crs,
                "sim_seconds": o.sim_seconds})
    return rows


def _match(outcome: FruitOutcome, fruits: list[FruitTruth],
           positions: np.ndarray) -> str | None:
    if not len(fruits):
        return None
    p = outcome.position_map
    distance = np.linalg.norm(positions - np.array([p.x, p.y, p.z]), axis=1)
    best = int(np.argmin(distance))
    return fruits[best].id if distance[best] <= MATCH_M else None


def _nominal(stop) -> bool:
    """The tree's nominal stop in the lane: where `recall_vs_oracle`'s positives are judged from."""
    return not stop.station and stop.side == "lane"


def _recall_vs_oracle(stops, attempts, in_bin: set[str],
                      feasible: Callable[[str], set[str]] | None) -> dict:
    none = {"recall_vs_oracle": None, "oracle_positives": None, "oracle_harvested": None}
    if feasible is None:
        return none
    positives: set[str] = set()
    for tree in {s.tree_id for s in stops if _nominal(s) and s.reached}:
        positives |= feasible(tree)
    if not positives:
        return none
    from_nominal = {match for _, match, nominal in attempts if nominal and match in in_bin}
    harvested = len(positives & from_nominal)
    return {"recall_vs_oracle": round(harvested / len(positives), 4),
            "oracle_positives": len(positives), "oracle_harvested": harvested}


def _spearman(attempts, in_bin: set[str]) -> float | None:
    his = [o.hi for o, _, _ in attempts if o.hi is not None]
    outcomes = [float(match in in_bin) for o, match, _ in attempts if o.hi is not None]
    if len(his) < 3 or len(set(outcomes)) < 2 or len(set(his)) < 2:
        return None
    rho = spearman_rho(np.array(his, float), np.array(outcomes, float))
    return None if math.isnan(rho) else round(rho, 4)


def spearman_rho(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation, ties at their mean rank (numpy: scipy.stats cost every
    demo's report 1.3 s to import)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return float(np.corrcoef(_ranks(a), _ranks(b))[0, 1])


def _ranks(values: np.ndarray) -> np.ndarray:
    order = np.argsort(values, kind="stable")
    _, first, counts = np.unique(values[order], return_index=True, return_counts=True)
    ranks = np.empty(len(values))
    ranks[order] = np.repeat(first + (counts + 1) / 2, counts)  # 1-based, mean over a tie
    return ranks


def grasp_oracle(world) -> Callable[[str], set[str]]:
    """`feasible` for `harvest_report`: the fruits of a tree whose true centre has a
    collision-free grasp from the tree's nominal stop (the arm stowed before it): the pick's own
    test, as base placement asks it."""
    from services.harvest.pick.station_check import station_grasp_check

    check = station_grasp_check(world.trees, world.obstacles)

    def feasible(tree_id: str) -> set[str]:
        stop = next(t for t in world.trees if t.id == tree_id).nominal_stop
        return {f.id for f in world.fruits if f.tree_id == tree_id
                and check((stop.x, stop.y, stop.yaw), np.array(f.position))}

    return feasible


def grasp_oracle_in_background(world) -> Callable[[str], set[str]]:
    """`grasp_oracle`'s verdicts on every tree, worked out on a daemon thread at the lowest CPU
    priority (while a mission runs, in time the fleet leaves idle: its report then waits for
    none of it); `feasible` waits for them, and works out itself any the thread could not."""
    verdicts: dict[str, set[str]] = {}
    done = threading.Event()

    def work() -> None:
        lowest_priority_for_this_thread()
        try:
            feasible = grasp_oracle(world)
            for tree in world.trees:
                verdicts[tree.id] = feasible(tree.id)
        except Exception:  # the report works it out again, and meets the error there
            logging.getLogger(__name__).warning("the grasp oracle's thread failed",
                                                exc_info=True)
        finally:
            done.set()

    threading.Thread(target=work, name="grasp-oracle", daemon=True).start()

    def feasible(tree_id: str) -> set[str]:
        done.wait()
        if tree_id not in verdicts:  # the thread failed: its error comes again, here
            verdicts[tree_id] = grasp_oracle(world)(tree_id)
        return verdicts[tree_id]

    return feasible
