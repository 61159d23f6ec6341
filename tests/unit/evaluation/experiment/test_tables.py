"""The tables from run records made here: two worlds' passes, a few Table 3 missions, a check
and the noise runs, every figure worked out by hand in the comments."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation.experiment.classify import Configuration
from evaluation.experiment.plan import RunSpec
from evaluation.experiment.tables import (
    Results,
    _round,
    _threshold,
    best_against,
    check_configuration,
    check_rows,
    estimated_by_world,
    estimated_rows,
    noise_rows,
    paired_rows,
    per_tree_rows,
    table1_configurations,
    table2_configurations,
    table3_rows,
    table3_world_rows,
    write_csv,
)
from services.harvest.reach.criterion import MapCriterion

CODE = "c" * 40
T975_1 = 12.7062047  # Student's t(0.975) with one degree of freedom, from the printed table
RI = Configuration("RI", MapCriterion((0.0, 1.0, 0.0), 50.0))
BASIC = Configuration("basic")
THRESHOLDS = {"map": {"thresholds": {"0:1:0@50": 0.5}}}


def _decision(fruit: str, ok: bool, ri: float, attempted: bool = True) -> dict:
    return {"stop": 1, "tree_id": "tree1", "side": "lane", "station": False, "fruit_id": fruit,
            "attempted": attempted, "outcome": "harvested" if ok else "failed", "code": None,
            "true_fruit": "t" + fruit, "in_bin": ok, "ri": ri, "mi": 0.0, "hi": 0.0,
            "crs": 0.0, "sim_seconds": 2.0 if attempted else 0.0}


def _record(spec: RunSpec, report: dict, wall: float, status: str = "done") -> dict:
    return {"key": spec.key(CODE), "spec": spec.as_dict(), "code": CODE, "status": status,
            "wall_seconds": wall, "report": report, **THRESHOLDS}


def _figures(harvested: int, seconds: float, **more) -> dict:
    return {"fruits": 10, "harvested": harvested, "success_rate": harvested / 10,
            "failed_attempts": 1, "error_rate": 0.1, "attempts": 4, "precision": 0.75,
            "recall_vs_oracle": 1.0, "oracle_positives": harvested, "oracle_harvested": harvested,
            "mission_seconds": seconds, "robot_seconds": seconds - 10.0,
            "compute_seconds": 10.0, **more}  # the planners' 10 s of it


# World 1: a, b, d harvested; c failed; e (RI 0.6) left out. basic: 3 of 10, precision 3/4.
# RI >= 0.5 selects a and c: 1 harvested, 1 failed, precision 1/2, recall_vs_pass 1/3, 100 - 4 s.
WORLD1 = [_decision("a", True, 0.9), _decision("b", True, 0.2), _decision("c", False, 0.8),
          _decision("d", True, 0.1), _decision("e", False, 0.6, attempted=False)]
# World 2: a, b, c harvested, d failed. RI selects a and b: 2 harvested, precision 1, 80 - 4 s.
WORLD2 = [_decision("a", True, 0.9), _decision("b", True, 0.7), _decision("c", True, 0.3),
          _decision("d", False, 0.1)]
PASS1 = _figures(3, 100.0, decisions=WORLD1, per_tree={"tree1": {"harvested": 2, "fruits": 6},
                                                       "tree2": {"harvested": 1, "fruits": 4}})
PASS2 = _figures(3, 80.0, decisions=WORLD2, per_tree={"tree1": {"harvested": 3, "fruits": 5}})


def _records() -> list[dict]:
    mission = {"fruits": 10, "mission_seconds": 70.0,
               "decisions": [_decision("a", True, 0.9), _decision("x", False, 0.9)]}
    check = {"weights": (0.0, 1.0, 0.0), "percentile": 50.0}
    return [
        _record(RunSpec(1, "basic", "lane"), PASS1, 50.0),
        _record(RunSpec(2, "basic", "lane"), PASS2, 70.0),
        _record(RunSpec(1, "basic", "lane", replicate=1), _figures(
            4, 90.0, decisions=WORLD2), 60.0),
        _record(RunSpec(1, "basic", "lane", replicate=2), _figures(
            5, 110.0, decisions=WORLD1), 80.0),
        _record(RunSpec(1, "rm", "lane"), _figures(
            2, 60.0, per_tree={"tree1": {"harvested": 2, "fruits": 6}}), 30.0),
        _record(RunSpec(2, "rm", "lane"), _figures(4, 50.0), 40.0),
        _record(RunSpec(1, "irm", "lane"), _figures(5, 90.0), 45.0),
        _record(RunSpec(1, "basic", "both"), _figures(6, 120.0), 55.0),
        _record(RunSpec(1, "rm", "lane", **check), mission, 20.0),
        _record(RunSpec(3, "rm", "lane", **check), mission, 20.0),  # no pass of world 3
        {"key": RunSpec(2, "irm", "both").key(CODE), "status": "missing",
         "spec": RunSpec(2, "irm", "both").as_dict()},
        {"key": RunSpec(2, "rm", "lane", **check).key(CODE), "status": "missing",
         "spec": RunSpec(2, "rm", "lane", **check).as_dict()},
    ]


@pytest.fixture
def results() -> Results:
    return Results.of(_records())


def test_the_configurations_of_tables_1_and_2() -> None:
    table1 = table1_configurations((20.0,))
    assert [(c.label, c.key) for c in table1] == [("basic", "basic"), ("RI", "0:1:0@20"),
                                                  ("MI", "0:0:1@20")]
    table2 = table2_configurations(((5, 3, 2), (6, 3, 1)), (20.0, 40.0))
    assert [c.key for c in table2] == ["5:3:2@20", "5:3:2@40", "6:3:1@20", "6:3:1@40"]
    assert [c.label for c in table2] == ["5:3:2", "5:3:2", "6:3:1", "6:3:1"]
    assert table2[0].criterion == MapCriterion((5.0, 3.0, 2.0), 20.0)


def test_a_checks_configuration_is_named_by_its_index_or_its_ratio() -> None:
    assert check_configuration((0.0, 1.0, 0.0), 50.0) == RI
    assert check_configuration((0, 0, 1), 30.0).label == "MI"
    ratio = check_configuration((5, 3, 2), 40.0)
    assert ratio.label == "5:3:2" and ratio.criterion == MapCriterion((5.0, 3.0, 2.0), 40.0)


def test_the_records_are_sorted_by_what_they_are_for(results) -> None:
    assert sorted(results.passes) == [1, 2]
    assert results.passes[1]["report"] is not None and results.passes[2]["wall_seconds"] == 70.0
    # the first seed's pass, then its replicates in key order
    assert [r["wall_seconds"] for r in results.replicates] == [50.0, 60.0, 80.0]
    assert sorted(results.missions) == [("basic", "both"), ("basic", "lane"), ("irm", "lane"),
                                        ("rm", "lane")]
    assert sorted(results.missions[("rm", "lane")]) == [1, 2]
    assert list(results.checks) == [((0.0, 1.0, 0.0), 50.0)]
    assert sorted(results.checks[((0.0, 1.0, 0.0), 50.0)]) == [1, 3]
    assert len(results.missing) == 2 and results.seeds == [1, 2]


def test_replicates_without_a_pass_stay_alone() -> None:
    records = [r for r in _records() if r["spec"]["replicate"] and r["status"] == "done"]
    assert [r["wall_seconds"] for r in Results.of(records).replicates] == [60.0, 80.0]


def test_replicates_whose_pass_went_missing_stay_alone_beside_other_passes() -> None:
    lost = RunSpec(1, "basic", "lane")
    records = [r for r in _records() if r["key"] != lost.key(CODE)]
    records.append({"key": lost.key(CODE), "status": "missing", "spec": lost.as_dict()})
    results = Results.of(records)
    assert sorted(results.passes) == [2]
    assert [r["wall_seconds"] for r in results.replicates] == [60.0, 80.0]


def test_a_threshold_recorded_is_used_else_the_map_is_asked() -> None:
    class Map:
        arrays = {"ri": np.array([0.0, 0.2, 0.4, 0.6, 0.8]), "mi": np.zeros(5),
                  "hi": np.zeros(5), "crs": np.zeros(5)}

    record = {"key": "k", **THRESHOLDS}
    assert _threshold(record, BASIC, None) is None
    assert _threshold(record, RI, None) == 0.5
    median = Configuration("RI", MapCriterion((0.0, 1.0, 0.0), 25.0))
    with pytest.raises(ValueError, match=r"^k has no threshold for 0:1:0@25: give the map"):
        _threshold(record, median, None)
    # the 25th percentile of the reachable RI 0.2, 0.4, 0.6, 0.8
    assert _threshold({"key": "k"}, median, Map()) == pytest.approx(0.35)


def test_best_against_asks_the_map_for_a_threshold_not_recorded(results) -> None:
    class Map:  # reachable RI 0.2, 0.4, 0.6, 0.8, 1.0: the 50th percentile 0.6
        arrays = {"ri": np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0]), "mi": np.zeros(6),
                  "hi": np.zeros(6), "crs": np.zeros(6)}

    unrecorded = Configuration("RI", MapCriterion((0.0, 1.0, 0.0), 60.0))
    # RI >= 0.68 (the 60th percentile): a and c (world 1), a and b (world 2): 0.1 and 0.2
    success = best_against(results, unrecorded, BASIC, Map())["success_rate"]
    assert success.mean == pytest.approx(-0.15)


def test_the_estimate_on_each_world(results) -> None:
    by_world = estimated_by_world(results, RI)
    assert sorted(by_world) == [1, 2]
    assert by_world[1]["harvested"] == 1 and by_world[2]["harvested"] == 2
    assert by_world[1]["seconds"] == pytest.approx(96.0)


def test_the_estimated_rows_are_means_over_the_worlds(results) -> None:
    basic, ri = estimated_rows(results, [BASIC, RI])
    assert basic["configuration"] == "basic" and basic["percentile"] is None
    assert basic["worlds"] == 2 and basic["selected_unattempted"] == 0
    assert (basic["harvested_mean"], basic["harvested_low"], basic["harvested_high"]) == (
        3.0, 3.0, 3.0)
    assert basic["seconds_mean"] == 90.0 and basic["precision_mean"] == 0.75
    assert ri["configuration"] == "RI" and ri["percentile"] == 50.0
    assert ri["selected_unattempted"] == 1  # e, in world 1
    # harvested 1 and 2: mean 1.5, s / sqrt(2) = 0.5
    assert ri["harvested_mean"] == 1.5
    assert ri["harvested_low"] == pytest.approx(1.5 - 0.5 * T975_1, abs=1e-4)
    assert ri["harvested_high"] == pytest.approx(1.5 + 0.5 * T975_1, abs=1e-4)
    assert ri["success_rate_mean"] == pytest.approx(0.15)
    assert ri["failed_attempts_mean"] == 0.5 and ri["error_rate_mean"] == pytest.approx(0.05)
    assert ri["precision_mean"] == 0.75 and ri["recall_vs_pass_mean"] == pytest.approx(0.5)
    assert ri["seconds_mean"] == 86.0
    # rates pooled over the worlds' counts: RI harvested 1 + 2 of 10 + 10 fruits, hit 1 + 2 of
    # 2 + 2 attempts; basic hit 3 + 3 of 4 + 4
    assert (ri["success_rate_successes"], ri["success_rate_trials"]) == (3, 20)
    assert (ri["precision_successes"], ri["precision_trials"]) == (3, 4)
    assert (basic["precision_successes"], basic["precision_trials"]) == (6, 8)
    assert ri["harvested_by_world"] == [1.0, 2.0]
    # every row estimated; RI @ 50's checks ran on worlds 1 and 3 (2's is missing)
    assert basic["estimated"] and ri["estimated"]
    assert (basic["checked_worlds"], ri["checked_worlds"]) == (0, 2)


def test_best_against_another_configuration_that_wins(results) -> None:
    # RI "best" against basic, which harvests more: success 0.1 - 0.3 and 0.2 - 0.3
    # (mean -0.15, s / sqrt(2) = 0.05); precision 0.5 - 0.75 and 1 - 0.75 (mean 0, 0.25)
    difference = best_against(results, RI, BASIC)
    assert set(difference) == {"success_rate", "precision"}
    success, precision = difference["success_rate"], difference["precision"]
    assert success.n == 2 and success.mean == pytest.approx(-0.15)
    assert (success.low, success.high) == pytest.approx((-0.15 - 0.05 * T975_1,
                                                         -0.15 + 0.05 * T975_1))
    assert precision.mean == pytest.approx(0.0)
    assert precision.high == pytest.approx(0.25 * T975_1)
    reverse = best_against(results, BASIC, RI)["success_rate"]
    assert reverse.mean == pytest.approx(0.15)


def test_table3_rows_in_the_papers_order_with_the_missing_counted(results) -> None:
    rows = table3_rows(results)
    assert [(r["system"], r["sides"]) for r in rows] == [
        ("basic", "lane"), ("rm", "lane"), ("irm", "lane"), ("basic", "both")]
    rm = rows[1]
    # the missing check of rm in the lane is not a Table 3 run
    assert rm["worlds"] == 2 and rm["missing"] == 0
    assert rm["harvested_mean"] == 3.0 and rm["success_rate_mean"] == pytest.approx(0.3)
    assert rm["mission_seconds_mean"] == 55.0 and rm["wall_seconds_mean"] == 35.0
    assert rm["precision_mean"] == 0.75 and rm["recall_vs_oracle_mean"] == 1.0
    assert rm["failed_attempts_mean"] == 1.0 and rm["error_rate_mean"] == pytest.approx(0.1)
    # 60 and 50 s: mean 55, s / sqrt(2) = 5
    assert rm["mission_seconds_high"] == pytest.approx(55 + 5 * T975_1, abs=1e-4)
    assert all(r["missing"] == 0 for r in rows)


def test_a_missing_table3_run_is_counted_on_its_row() -> None:
    records = [r for r in _records() if r["spec"]["system"] != "irm" or r["status"] == "done"]
    lost = RunSpec(2, "irm", "lane")
    records.append({"key": lost.key(CODE), "status": "missing", "spec": lost.as_dict()})
    irm = next(r for r in table3_rows(Results.of(records)) if r["system"] == "irm")
    assert irm["missing"] == 1 and irm["worlds"] == 1


def test_the_paired_differences_on_the_worlds_both_ran(results) -> None:
    rows = {(r["difference"], r["metric"]): r for r in paired_rows(results)}
    assert all(r["sides"] == "lane" for r in rows.values())  # no pair from both lanes
    assert list(rows) == [("irm - basic", "success_rate"), ("irm - rm", "success_rate"),
                          ("rm - basic", "success_rate"), ("rm - basic", "robot_seconds"),
                          ("irm - basic", "robot_seconds")]
    one = rows[("irm - rm", "success_rate")]  # world 1 only: 0.5 - 0.2
    assert one["worlds"] == 1 and one["value_mean"] == pytest.approx(0.3)
    assert one["value_low"] is None and one["value_high"] is None
    assert rows[("irm - basic", "success_rate")]["value_mean"] == pytest.approx(0.2)
    assert rows[("irm - basic", "robot_seconds")]["value_mean"] == pytest.approx(-10.0)
    # the robot's 50 - 90 and 40 - 70: -35, s / sqrt(2) 5
    time = rows[("rm - basic", "robot_seconds")]
    assert time["worlds"] == 2 and time["value_mean"] == -35.0
    assert time["value_low"] == pytest.approx(-35 - 5 * T975_1, abs=1e-4)
    harvest = rows[("rm - basic", "success_rate")]  # -0.1 and +0.1
    assert harvest["value_mean"] == pytest.approx(0.0)
    assert harvest["value_high"] == pytest.approx(0.1 * T975_1, abs=1e-4)


def test_the_paired_differences_from_both_lanes() -> None:
    records = [*_records(), _record(RunSpec(1, "irm", "both"), _figures(8, 100.0), 50.0)]
    rows = [r for r in paired_rows(Results.of(records)) if r["sides"] == "both"]
    assert [(r["difference"], r["metric"]) for r in rows] == [
        ("irm - basic", "success_rate"), ("irm - basic", "robot_seconds")]
    assert rows[0]["value_mean"] == pytest.approx(0.2) and rows[1]["value_mean"] == -20.0


def test_per_tree_rows(results) -> None:
    rows = {(r["system"], r["sides"], r["tree"]): r for r in per_tree_rows(results)}
    assert list(rows) == [("basic", "lane", "tree1"), ("basic", "lane", "tree2"),
                          ("rm", "lane", "tree1")]
    tree1 = rows[("basic", "lane", "tree1")]  # 2 and 3 of 6 and 5 fruits
    assert tree1["harvested_mean"] == 2.5 and tree1["fruits_mean"] == 5.5
    assert tree1["harvested_high"] == pytest.approx(2.5 + 0.5 * T975_1, abs=1e-4)
    tree2 = rows[("basic", "lane", "tree2")]  # world 1 only
    assert tree2["harvested_mean"] == 1.0 and tree2["harvested_low"] is None
    assert tree2["fruits_mean"] == 4.0
    assert rows[("rm", "lane", "tree1")]["harvested_mean"] == 2.0


def test_the_check_beside_the_estimate_of_the_same_world(results) -> None:
    (row,) = check_rows(results)  # world 3 has no pass
    # real: a harvested, x failed of 10 fruits in 70 s; of the pass's t_a, t_b, t_d, t_a
    assert row == {"configuration": "RI", "percentile": 50.0, "seed": 1,
                   "estimated_harvested": 1.0, "estimated_success_rate": 0.1,
                   "estimated_failed_attempts": 1.0, "estimated_error_rate": 0.1,
                   "estimated_precision": 0.5, "estimated_recall_vs_pass": 0.3333,
                   "estimated_seconds": 96.0,
                   "real_harvested": 1.0, "real_success_rate": 0.1,
                   "real_failed_attempts": 1.0, "real_error_rate": 0.1,
                   "real_precision": 0.5, "real_recall_vs_pass": 0.3333, "real_seconds": 70.0}


def test_the_noise_of_the_first_worlds_pass(results) -> None:
    rows = {r["figure"]: r for r in noise_rows(results, [RI])}
    assert list(rows) == ["harvested", "success_rate", "failed_attempts", "mission_seconds",
                          "wall_seconds", "estimated success 0:1:0@50"]
    # harvested 3, 4, 5; mission 100, 90, 110 s; wall 50, 60, 80 s
    assert rows["harvested"] == {"figure": "harvested", "runs": 3, "mean": 4.0, "sd": 1.0,
                                 "range": 2.0}
    assert rows["mission_seconds"]["mean"] == 100.0 and rows["mission_seconds"]["sd"] == 10.0
    assert rows["wall_seconds"]["range"] == 30.0 and rows["wall_seconds"]["sd"] == 15.2753
    assert rows["success_rate"]["range"] == pytest.approx(0.2)
    assert rows["failed_attempts"]["sd"] == 0.0
    # RI's estimated success on worlds 1, 2, 1's decisions: 0.1, 0.2, 0.1
    assert rows["estimated success 0:1:0@50"]["mean"] == pytest.approx(0.1333)
    assert rows["estimated success 0:1:0@50"]["range"] == pytest.approx(0.1)


def test_no_noise_rows_without_two_runs_of_the_world() -> None:
    records = [r for r in _records() if not r["spec"]["replicate"]]
    assert noise_rows(Results.of(records), [RI]) == []
    one = [r for r in records if r["spec"]["system"] != "basic"]
    one.append(_record(RunSpec(1, "basic", "lane", replicate=1), PASS1, 50.0))
    assert noise_rows(Results.of(one), [RI]) == []  # the replicate alone, no pass beside it


def test_the_world_rows_of_table3(results) -> None:
    rows = table3_world_rows(results)
    assert [(r["system"], r["sides"], r["seed"]) for r in rows] == [
        ("basic", "both", 1), ("basic", "lane", 1), ("basic", "lane", 2), ("irm", "lane", 1),
        ("rm", "lane", 1), ("rm", "lane", 2)]
    assert rows[4] == {"system": "rm", "sides": "lane", "seed": 1, "success_rate": 0.2,
                       "mission_seconds": 60.0, "robot_seconds": 50.0, "compute_seconds": 10.0}


def test_a_csv_has_every_rows_columns_in_first_seen_order(tmp_path) -> None:
    path = write_csv(tmp_path / "t.csv", [{"a": 1, "b": None}, {"c": "x", "a": 2}])
    assert path == tmp_path / "t.csv"
    assert path.read_bytes() == b"a,b,c\r\n1,,\r\n2,,x\r\n"


class _Map:
    """Reachable RI 0.2, 0.4, 0.6, 0.8 (MI, HI 0): RI's 50th percentile 0.5, 25th 0.35."""

    arrays = {"ri": np.array([0.0, 0.2, 0.4, 0.6, 0.8]), "mi": np.zeros(5), "hi": np.zeros(5),
              "crs": np.zeros(5)}


def _unrecorded() -> list[dict]:
    return [{k: v for k, v in r.items() if k != "map"} for r in _records()]


def test_every_table_asks_the_map_for_the_thresholds_not_recorded() -> None:
    results = Results.of(_unrecorded())
    (ri,) = estimated_rows(results, [RI], _Map())  # the same 0.5 as recorded elsewhere here
    assert ri["harvested_mean"] == 1.5 and ri["seconds_mean"] == 86.0
    (check,) = check_rows(results, _Map())
    assert check["estimated_harvested"] == 1.0 and check["estimated_seconds"] == 96.0
    rows = noise_rows(results, [RI], _Map())
    assert rows[-1]["mean"] == pytest.approx(0.1333)
    with pytest.raises(ValueError, match="give the map"):
        check_rows(results)


def test_a_check_of_a_world_without_a_pass_is_skipped_not_the_end() -> None:
    check = {"weights": (0.0, 1.0, 0.0), "percentile": 50.0}
    records = [r for r in _records() if r["key"] != RunSpec(1, "basic", "lane").key(CODE)]
    records.append(_record(RunSpec(2, "rm", "lane", **check), {
        "fruits": 10, "mission_seconds": 60.0, "decisions": [_decision("a", True, 0.9)]}, 20.0))
    assert [r["seed"] for r in check_rows(Results.of(records))] == [2]


def test_the_noise_of_the_pass_and_one_replicate() -> None:
    records = [r for r in _records() if r["spec"]["replicate"] != 2]
    rows = noise_rows(Results.of(records), [])
    assert rows[0] == {"figure": "harvested", "runs": 2, "mean": 3.5, "sd": 0.7071, "range": 1.0}


def test_a_trees_mean_fruit_is_rounded_to_two_places() -> None:
    records = [_record(RunSpec(s, "rm", "lane"), _figures(
        2, 60.0, per_tree={"tree1": {"harvested": 1, "fruits": f}}), 30.0)
        for s, f in ((1, 1), (2, 2), (3, 2))]
    (row,) = per_tree_rows(Results.of(records))
    assert row["fruits_mean"] == 1.67  # 5 / 3


def test_a_check_figure_is_rounded_and_none_kept() -> None:
    assert _round(None) is None and _round(2 / 3) == 0.6667 and _round(3) == 3.0
