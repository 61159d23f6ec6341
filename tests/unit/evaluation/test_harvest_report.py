"""The harvest report of a made-up mission, every figure worked out by hand here.

Two trees: t1 holds a, b, c, d and t2 holds e, f, g. The robot stops at t1's nominal stop,
then at a station planned for t1, then at t2's nominal stop. What it did there, and what the
simulator's truth says became of each fruit:

    stop                   outcome (robot's belief)  hi    truth after  counts as
    t1 nominal (lane)      a harvested               0.8   harvested    attempt, success
                           b harvested               0.5   dropped      attempt, failure
                           c skipped                 -     -            detected only
                           ghost failed              0.2   (no fruit)   attempt, failure
    t1 station             c harvested               0.6   harvested    attempt, success
    t2 nominal (lane)      e harvested               0.9   harvested    attempt, success
                           f failed                  0.1   on the tree  attempt, failure

d is never seen; g is missing from the truth after the mission, so it keeps its state before
(on the tree). The ghost is a perceived fruit with no true fruit within 5 cm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import spearmanr

import evaluation.harvest_report as report_module
from evaluation.contact_events import ContactEvent
from evaluation.harvest_report import (
    grasp_oracle,
    grasp_oracle_in_background,
    harvest_report,
    spearman_rho,
)
from schemas.geometry import Pose2D, Vector3
from schemas.harvest import FruitOutcome
from schemas.mission import MissionResult, StopReport
from schemas.sim import FruitTruth
from services.sim.worldgen import generate_world

WHERE = {"a": (1.0, -0.5, 1.0), "b": (1.2, -0.5, 1.2), "c": (1.4, -0.5, 1.0),
         "d": (0.8, -0.5, 1.4), "e": (4.0, -0.5, 1.0), "f": (4.2, -0.5, 1.2),
         "g": (4.4, -0.5, 1.4)}
GHOST = (2.5, -0.5, 1.0)  # 1.1 m from the nearest fruit
TREE = {"a": "t1", "b": "t1", "c": "t1", "d": "t1", "e": "t2", "f": "t2", "g": "t2"}
AFTER = {"a": "harvested", "b": "dropped", "c": "harvested", "d": "on_tree", "e": "harvested",
         "f": "on_tree"}  # no word of g
FEASIBLE = {"t1": {"a", "b", "d"}, "t2": {"e", "f"}}  # graspable from the nominal stop


def _truth(fruit_id: str, state: str) -> FruitTruth:
    x, y, z = WHERE[fruit_id]
    return FruitTruth(id=fruit_id, tree_id=TREE[fruit_id], position=Vector3(x=x, y=y, z=z),
                      radius=0.04, state=state)


def _outcome(fruit_id: str, outcome: str, hi: float | None = None) -> FruitOutcome:
    """As perception placed it: 1 cm off the truth in x, 2 cm in z (inside the 5 cm match)."""
    x, y, z = GHOST if fruit_id == "ghost" else WHERE[fruit_id]
    return FruitOutcome(fruit_id=fruit_id, outcome=outcome, hi=hi,
                        position_map=Vector3(x=x + 0.01, y=y, z=z - 0.02))


def _stop(tree_id: str, outcomes: list[FruitOutcome], sim_seconds: float,
          harvest_seconds: float, station: bool = False) -> StopReport:
    return StopReport(tree_id=tree_id, target=Pose2D(x=0.0, y=-1.2, yaw=math.pi / 2),
                      reached=True, position_error_m=0.01, yaw_error_deg=0.5,
                      sim_seconds=sim_seconds, harvest_seconds=harvest_seconds,
                      compute_seconds=sim_seconds / 10,  # the planners' share, made up
                      station=station, side="lane", outcomes=outcomes)


MISSION = MissionResult(kind="harvest", system="irm", sim_seconds=105.0, wall_seconds=60.0, stops=[
    _stop("t1", [_outcome("a", "harvested", 0.8), _outcome("b", "harvested", 0.5),
                 _outcome("c", "skipped"), _outcome("ghost", "failed", 0.2)], 30.0, 20.0),
    _stop("t1", [_outcome("c", "harvested", 0.6)], 10.0, 5.0, station=True),
    _stop("t2", [_outcome("e", "harvested", 0.9), _outcome("f", "failed", 0.1)], 25.0, 15.0),
])
BEFORE = [_truth(i, "on_tree") for i in WHERE]
AFTER_TRUTH = [_truth(i, state) for i, state in AFTER.items()]


def test_a_made_up_missions_figures_are_the_ones_worked_out_by_hand() -> None:
    report = harvest_report(MISSION, BEFORE, AFTER_TRUTH, lambda tree: FEASIBLE[tree])
    per_tree = report.pop("per_tree")
    report.pop("decisions")  # next test
    assert report.pop("paper") == {"success_rate": 0.90, "sim_seconds": None}  # Table 3, irm
    assert report == {
        "fruits": 7,
        "detected": 5,  # a, b, c, e, f: d was never seen, the ghost matches no fruit
        "attempts": 6,  # a, b, ghost, c (at the station), e, f: c's skip is no attempt
        "harvested": 3,  # a, c, e in the bin; b, which the robot believes harvested, dropped
        "failed_attempts": 3,  # b, the ghost, f
        "dropped": 1,  # b
        "success_rate": 0.4286,  # 3 harvested / 7 fruits
        "error_rate": 0.4286,  # 3 failed attempts / 7 fruits
        "precision": 0.5,  # 3 attempts whose fruit is in the bin / 6 attempts
        # positives: the feasible fruits of the trees whose nominal stop was reached, {a, b, d}
        # and {e, f}; harvested from a nominal stop: a and e (c came from the station): 2 / 5
        "recall_vs_oracle": 0.4, "oracle_positives": 5, "oracle_harvested": 2,
        # his 0.8 0.5 0.2 0.6 0.9 0.1 rank 5 3 2 4 6 1; outcomes 1 0 0 1 1 0 rank (ties
        # averaged) 5 2 2 5 5 2; about the mean 3.5 the products sum to 13.5, the squares to
        # 17.5 and 13.5: rho = 13.5 / sqrt(17.5 * 13.5) = 0.87831
        "hi_outcome_spearman": 0.8783,
        "sim_seconds": 105.0,  # (30 + 20) + (10 + 5) + (25 + 15)
        "compute_seconds": 6.5,  # 3 + 1 + 2.5
        # no contacts heard: not counted
        "collisions": None, "foliage_contacts": None, "fruit_contacts": None, "contacts": [],
    }
    assert per_tree == {
        "t1": {
            "fruits": 4, "detected": 3, "attempts": 4, "harvested": 2, "failed_attempts": 2,
            "dropped": 1,  # b
            "success_rate": 0.5, "error_rate": 0.5,  # 2 / 4 each
            "precision": 0.5,  # a and c of a, b, the ghost, c
            "recall_vs_oracle": 0.3333,  # of {a, b, d}, a alone from the nominal stop
            "oracle_positives": 3, "oracle_harvested": 1,
            # his 0.8 0.5 0.2 0.6 rank 4 2 1 3; outcomes 1 0 0 1 rank 3.5 1.5 1.5 3.5; about
            # 2.5 the products sum to 4, the squares to 5 and 4: rho = 4 / sqrt(20) = 0.89443
            "hi_outcome_spearman": 0.8944,
            "sim_seconds": 65.0,  # (30 + 20) + (10 + 5)
            "compute_seconds": 4.0,  # 3 + 1
        },
        "t2": {
            "fruits": 3, "detected": 2, "attempts": 2, "harvested": 1, "failed_attempts": 1,
            "dropped": 0,
            "success_rate": 0.3333, "error_rate": 0.3333,  # 1 / 3 each: g counts, unseen
            "precision": 0.5,  # e of e and f
            "recall_vs_oracle": 0.5,  # of {e, f}, e
            "oracle_positives": 2, "oracle_harvested": 1,
            "hi_outcome_spearman": None,  # two attempts are too few to rank
            "sim_seconds": 40.0,  # 25 + 15
            "compute_seconds": 2.5,
        },
    }


def _event(link: str, body: str, kind: str, first: float) -> ContactEvent:
    return ContactEvent(link, body, kind, first, first + 0.08, 0.01)


def test_collisions_are_wood_post_and_crate_events_and_dropped_every_fruit_on_the_ground(
        ) -> None:
    events = [_event("link3", "t1/branch_0", "wood", 10.0),
              _event("link6", "t1/branch_0", "wood", 10.0),  # another link: its own event
              _event("base_link", "post1", "post", 20.0),
              _event("link2", "crate1", "crate", 30.0),
              _event("link6", "t1/leaf_3", "foliage", 11.0),
              _event("link6", "t1/leaf_3", "foliage", 14.0),  # again, later
              _event("link5", "d", "fruit", 12.0),
              _event("base_link", "the map edge", "edge", 40.0)]  # a bump, not a body
    after = [*AFTER_TRUTH, _truth("g", "dropped")]  # g knocked off, never attempted
    report = harvest_report(MISSION, BEFORE, after, contacts=events)
    assert (report["collisions"], report["foliage_contacts"], report["fruit_contacts"]) == (
        4, 2, 1)
    assert report["dropped"] == 2  # b released away from the bin, g knocked off
    assert (report["per_tree"]["t1"]["dropped"], report["per_tree"]["t2"]["dropped"]) == (1, 1)
    assert report["contacts"][0] == {"link": "link3", "body": "t1/branch_0", "kind": "wood",
                                     "first_s": 10.0, "last_s": 10.08, "max_depth_m": 0.01}
    assert len(report["contacts"]) == 8


def test_every_decision_is_listed_with_its_true_fruit_and_whether_that_is_in_the_bin() -> None:
    decisions = harvest_report(MISSION, BEFORE, AFTER_TRUTH)["decisions"]
    rows = [(d["stop"], d["fruit_id"], d["attempted"], d["true_fruit"], d["in_bin"])
            for d in decisions]
    assert rows == [(1, "a", True, "a", True), (1, "b", True, "b", False),  # b was dropped
                    (1, "c", False, "c", True),  # skipped here, harvested at the station
                    (1, "ghost", True, None, False), (2, "c", True, "c", True),
                    (3, "e", True, "e", True), (3, "f", True, "f", False)]
    assert decisions[0]["hi"] == 0.8 and decisions[4]["station"] is True


def test_without_an_oracle_or_an_attempt_there_is_no_recall_or_precision() -> None:
    report = harvest_report(MISSION, BEFORE, AFTER_TRUTH)
    assert report["recall_vs_oracle"] is None
    assert report["per_tree"]["t1"]["recall_vs_oracle"] is None
    idle = MissionResult(kind="harvest", system="basic", sim_seconds=30.0, wall_seconds=20.0,
                         stops=[_stop("t1", [_outcome("a", "skipped")], 30.0, 0.0)])
    report = harvest_report(idle, BEFORE, BEFORE, lambda tree: FEASIBLE[tree])
    assert (report["attempts"], report["precision"], report["detected"]) == (0, None, 1)
    assert report["recall_vs_oracle"] == 0.0  # {a, b, d} were feasible, none was harvested
    assert report["paper"] == {"success_rate": 0.66, "sim_seconds": 596.06}  # Table 3, basic


def test_spearman_rho_is_scipys_with_ties_and_without() -> None:
    rng = np.random.default_rng(2)
    for n in (3, 7, 40):
        for a, b in ((rng.random(n), rng.random(n)),
                     (rng.integers(0, 4, n).astype(float), rng.integers(0, 2, n).astype(float))):
            if len(set(b)) < 2 or len(set(a)) < 2:
                continue
            assert spearman_rho(a, b) == pytest.approx(spearmanr(a, b).statistic, abs=1e-12)
    assert math.isnan(spearman_rho(np.ones(4), np.arange(4.0)))  # no spread: no rank order


def test_the_oracle_worked_out_in_the_background_is_the_oracles(monkeypatch) -> None:
    world = generate_world(11)
    world = world.model_copy(update={"trees": world.trees[:2], "fruits": [
        f for f in world.fruits if f.tree_id in {t.id for t in world.trees[:2]}]})
    direct = grasp_oracle(world)
    expected = {t.id: direct(t.id) for t in world.trees}
    feasible = set().union(*expected.values())
    assert 0 < len(feasible) < len(world.fruits)
    assert {t.id: grasp_oracle_in_background(world)(t.id) for t in world.trees} == expected
    failing = iter([RuntimeError("the thread's try fails")])

    def flaky(w):
        for error in failing:
            raise error
        return grasp_oracle(w)

    monkeypatch.setattr(report_module, "grasp_oracle", flaky)
    assert {t.id: grasp_oracle_in_background(world)(t.id) for t in world.trees} == expected
