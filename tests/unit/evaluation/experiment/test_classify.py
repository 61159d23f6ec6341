"""Tables 1 and 2 from recorded attempts: a hand-made pass whose rows are worked out here."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation.experiment.classify import (
    Configuration,
    classify,
    ratio_label,
    real_row,
    thresholds,
)
from services.harvest.reach.criterion import MapCriterion


def _decision(fruit: str, truth: str | None, outcome: str, in_bin: bool, ri: float, mi: float,
              hi: float, seconds: float, attempted: bool = True) -> dict:
    return {"stop": 1, "tree_id": "tree1", "side": "lane", "station": False,
            "fruit_id": fruit, "attempted": attempted, "outcome": outcome, "code": None,
            "true_fruit": truth, "in_bin": in_bin, "ri": ri, "mi": mi, "hi": hi,
            "crs": (5 * hi + 3 * ri + 2 * mi) / 10, "sim_seconds": seconds}


# A world of 10 fruits; the pass attempted five and left one outside the workspace.
#            fruit truth outcome      in bin  RI   MI   HI   seconds
PASS = {"fruits": 10, "mission_seconds": 100.0, "decisions": [
    _decision("a", "t1", "harvested", True, 0.9, 0.2, 0.8, 5.0),
    _decision("b", "t2", "harvested", True, 0.3, 0.9, 0.6, 6.0),
    _decision("c", "t3", "failed", False, 0.2, 0.1, 0.1, 9.0),
    _decision("d", None, "failed", False, 0.8, 0.5, 0.0, 8.0),   # perceived, no true fruit
    _decision("e", "t5", "harvested", True, 0.6, 0.4, 0.9, 4.0),
    _decision("f", "t6", "skipped", False, 0.7, 0.7, 0.7, 0.0, attempted=False),
]}


def test_basic_selects_every_attempt_of_the_pass() -> None:
    row = classify(PASS, Configuration("basic"), None)
    # 5 attempts, 3 harvested (t1, t2, t5), 2 failed; positives are those 3
    assert row["attempts"] == 5 and row["harvested"] == 3 and row["failed_attempts"] == 2
    assert row["success_rate"] == pytest.approx(0.3) and row["error_rate"] == pytest.approx(0.2)
    assert row["precision"] == pytest.approx(0.6) and row["recall_vs_pass"] == pytest.approx(1.0)
    assert row["seconds"] == pytest.approx(100.0)  # nothing left out
    assert row["selected_unattempted"] == 0


def test_ri_alone_at_a_threshold_selects_by_ri() -> None:
    # RI >= 0.5: a (0.9), d (0.8), e (0.6); and f (0.7), which the pass did not attempt
    row = classify(PASS, Configuration("RI", MapCriterion((0, 1, 0), 50)), 0.5)
    assert row["attempts"] == 3 and row["harvested"] == 2 and row["failed_attempts"] == 1
    assert row["success_rate"] == pytest.approx(0.2) and row["error_rate"] == pytest.approx(0.1)
    assert row["precision"] == pytest.approx(2 / 3)
    assert row["recall_vs_pass"] == pytest.approx(2 / 3)
    assert row["seconds"] == pytest.approx(100.0 - 6.0 - 9.0)  # b and c left out
    assert row["selected_unattempted"] == 1


def test_a_ratio_weights_hi_ri_mi_in_that_order() -> None:
    # 5:3:2 scores: a 0.71, b 0.57, c 0.13, d 0.34, e 0.71; at 0.5: a, b, e, all harvested
    row = classify(PASS, Configuration("5:3:2", MapCriterion((5, 3, 2), 40)), 0.5)
    assert row["attempts"] == 3 and row["harvested"] == 3 and row["failed_attempts"] == 0
    assert row["precision"] == pytest.approx(1.0) and row["recall_vs_pass"] == pytest.approx(1.0)
    assert row["seconds"] == pytest.approx(100.0 - 9.0 - 8.0)
    # the same threshold with the weights reversed (2:3:5, MI first) picks otherwise:
    # a 0.53, b 0.66, c 0.13, d 0.49, e 0.56: d, a failure, now passes too
    swapped = classify(PASS, Configuration("2:3:5", MapCriterion((2, 3, 5), 40)), 0.45)
    assert swapped["attempts"] == 4 and swapped["failed_attempts"] == 1


def test_a_higher_threshold_never_selects_more() -> None:
    counts = [classify(PASS, Configuration("MI", MapCriterion((0, 0, 1), p)), t)["attempts"]
              for p, t in ((20, 0.15), (50, 0.45), (80, 0.85))]
    assert counts == [4, 2, 1]  # MI 0.2 0.9 0.1 0.5 0.4


def test_nothing_selected_has_no_precision() -> None:
    row = classify(PASS, Configuration("RI", MapCriterion((0, 1, 0), 99)), 0.95)
    assert row["attempts"] == 0 and row["precision"] is None and row["harvested"] == 0


def test_an_attempt_the_robot_believed_but_the_bin_denies_is_a_failure() -> None:
    wrong = {**PASS, "decisions": [_decision("a", "t1", "harvested", False, 0.9, 0.2, 0.8, 5.0)]}
    row = classify(wrong, Configuration("basic"), None)
    assert row["harvested"] == 0 and row["failed_attempts"] == 1 and row["recall_vs_pass"] is None


def test_a_real_mission_is_scored_against_the_same_worlds_pass() -> None:
    mission = {"fruits": 10, "mission_seconds": 70.0, "decisions": [
        _decision("a", "t1", "harvested", True, 0.9, 0.2, 0.8, 5.0),
        _decision("x", "t9", "harvested", True, 0.9, 0.2, 0.8, 5.0),  # the pass never got t9
        _decision("d", None, "failed", False, 0.8, 0.5, 0.0, 8.0)]}
    row = real_row(mission, PASS, "RI", 50)
    assert row["harvested"] == 2 and row["failed_attempts"] == 1
    assert row["precision"] == pytest.approx(2 / 3)
    assert row["recall_vs_pass"] == pytest.approx(1 / 3)  # of t1, t2, t5: t1
    assert row["seconds"] == 70.0


def test_a_configuration_is_keyed_by_its_ratio_and_percentile() -> None:
    assert Configuration("basic").key == "basic" and Configuration("basic").percentile is None
    ratio = Configuration("5:3:2", MapCriterion((5.0, 3.0, 2.0), 40.0))
    assert ratio.key == "5:3:2@40" and ratio.percentile == 40.0
    assert Configuration("x", MapCriterion((0.5, 1, 0), 37.5)).key == "0.5:1:0@37.5"
    assert Configuration("crs", MapCriterion(None, 20.0)).key == "crs@20"
    assert ratio_label((6.0, 3.0, 1.0)) == "6:3:1"


class _Map:
    def __init__(self, **arrays) -> None:
        self.arrays = {k: np.asarray(v, float) for k, v in arrays.items()}


def test_thresholds_are_each_criterions_percentile_over_the_map() -> None:
    # reachable voxels RI 0.2, 0.4, 0.6, 0.8 (the 0 is not reachable): RI's median 0.5;
    # MI over the same voxels 0.1, 0.3, 0.5, 0.9: its 50th percentile 0.4
    rmap = _Map(ri=[0.0, 0.2, 0.4, 0.6, 0.8], mi=[1.0, 0.1, 0.3, 0.5, 0.9],
                hi=[0.0] * 5, crs=[0.0] * 5)
    found = thresholds([Configuration("basic"), Configuration("RI", MapCriterion((0, 1, 0), 50)),
                        Configuration("MI", MapCriterion((0, 0, 1), 50))], rmap)
    assert found == pytest.approx({"0:1:0@50": 0.5, "0:0:1@50": 0.4})


def test_the_stations_and_the_other_side_are_not_the_lane_pass() -> None:
    station = {**_decision("s", "t7", "harvested", True, 0.9, 0.9, 0.9, 3.0), "station": True}
    far = {**_decision("g", "t8", "harvested", True, 0.9, 0.9, 0.9, 3.0), "side": "far"}
    row = classify({**PASS, "decisions": [*PASS["decisions"], station, far]},
                   Configuration("basic"), None)
    assert row["attempts"] == 5 and row["harvested"] == 3  # as without them
    assert row["configuration"] == "basic" and row["percentile"] is None


def test_the_row_names_its_configuration_and_percentile() -> None:
    row = classify(PASS, Configuration("RI", MapCriterion((0, 1, 0), 50)), 0.5)
    assert row["configuration"] == "RI" and row["percentile"] == 50


def test_an_attempt_without_indices_is_not_reachable_for_the_map() -> None:
    blank = {**_decision("z", "t9", "harvested", True, 0, 0, 0, 7.0),
             "ri": None, "mi": None, "hi": None, "crs": None}
    row = classify({**PASS, "decisions": [blank]},
                   Configuration("RI", MapCriterion((0, 1, 0), 50)), 0.0)
    assert row["attempts"] == 0 and row["seconds"] == pytest.approx(100.0 - 7.0)


def test_a_left_out_fruit_without_indices_is_not_counted_selected() -> None:
    blank = {**_decision("y", "t9", "skipped", False, 0, 0, 0, 0.0, attempted=False),
             "ri": None, "mi": None, "hi": None, "crs": None}
    row = classify({**PASS, "decisions": [*PASS["decisions"], blank]},
                   Configuration("RI", MapCriterion((0, 1, 0), 50)), 0.0)
    assert row["selected_unattempted"] == 1  # f only


def test_a_criterion_without_a_threshold_is_refused() -> None:
    with pytest.raises(ValueError, match=r"no threshold recorded for 0:1:0@50"):
        classify(PASS, Configuration("RI", MapCriterion((0, 1, 0), 50)), None)


def test_a_world_of_no_fruits_divides_by_one() -> None:
    row = classify({**PASS, "fruits": 0}, Configuration("basic"), None)
    assert row["success_rate"] == 3.0 and row["error_rate"] == 2.0
    real = real_row({**PASS, "fruits": 0}, PASS, "basic", None)
    assert real["success_rate"] == 3.0 and real["error_rate"] == 2.0


def test_a_bin_flag_that_is_truthy_counts_as_in_the_bin() -> None:
    counted = {**PASS, "decisions": [
        {**_decision("a", "t1", "harvested", True, 0.9, 0.2, 0.8, 5.0), "in_bin": 1}]}
    assert classify(counted, Configuration("basic"), None)["harvested"] == 1


def test_the_real_row_in_full() -> None:
    mission = {"fruits": 10, "mission_seconds": 70.0, "decisions": [
        _decision("a", "t1", "harvested", True, 0.9, 0.2, 0.8, 5.0),
        {**_decision("s", "t2", "harvested", True, 0.9, 0.2, 0.8, 5.0), "station": True},
        _decision("d", None, "failed", False, 0.8, 0.5, 0.0, 8.0),
        _decision("f", "t6", "skipped", False, 0.7, 0.7, 0.7, 0.0, attempted=False)]}
    # every attempt counts, the station's too: a, s, d; harvested t1 and t2 of t1, t2, t5
    assert real_row(mission, PASS, "5:3:2", 40.0) == pytest.approx({
        "configuration": "5:3:2", "percentile": 40.0, "attempts": 3, "harvested": 2,
        "failed_attempts": 1, "success_rate": 0.2, "error_rate": 0.1, "precision": 2 / 3,
        "recall_vs_pass": 2 / 3, "seconds": 70.0, "selected_unattempted": 0})


def test_a_real_mission_with_nothing_attempted_has_no_precision_and_no_recall() -> None:
    empty = {"fruits": 10, "mission_seconds": 30.0, "decisions": []}
    row = real_row(empty, {"decisions": []}, "RI", 50.0)
    assert row["attempts"] == 0 and row["precision"] is None and row["recall_vs_pass"] is None
