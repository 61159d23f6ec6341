"""report.md's sections and verdicts from rows made here, each line spelled out by hand (the
paired comparison of a best trade-off that is not the paper's on passes made here too)."""

from __future__ import annotations

import numpy as np
import pytest

from evaluation.experiment.plan import RunSpec
from evaluation.experiment.report import (
    _best_trade_off,
    _checks_section,
    _estimate_section,
    _markdown,
    _noise_section,
    _num,
    _table3_section,
    _verdicts,
    _within,
    configurations_for,
    load_records,
    mean_of,
    tables_of,
)
from evaluation.experiment.stats import Interval
from evaluation.experiment.sweep import RUNS_DIR, write_record
from evaluation.experiment.tables import Results, table2_configurations
from tests.unit.evaluation.experiment.test_tables import CODE, _records

T975_1 = 12.7062047  # Student's t(0.975) with one degree of freedom, from the printed table


def _interval(name: str, mean, low=None, high=None) -> dict:
    return {f"{name}_mean": mean, f"{name}_low": low, f"{name}_high": high}


def _estimate_row(configuration, percentile) -> dict:
    return {"configuration": configuration, "percentile": percentile, "worlds": 2,
            **_interval("harvested", 3.0, 2.0, 4.0), **_interval("success_rate", 0.3, 0.2, 0.4),
            **_interval("error_rate", 0.05), **_interval("precision", None),
            **_interval("recall_vs_pass", 1.0, 1.0, 1.0),
            **_interval("seconds", 86.4, 80.0, 92.8)}


def test_an_estimate_section_line_by_line() -> None:
    assert _estimate_section("T", [], {}) == []
    checked = _estimate_row("5:3:2", 40.0) | {"checked_worlds": 3}
    lines = _estimate_section("Table 9: x", [checked, _estimate_row("basic", None)],
                              {("5:3:2", 40.0): "best"})
    assert lines == [
        "", "## Table 9: x", "",
        "Classified from each world's exhaustive pass (basic in the lane alone; "
        "docs/experiments.md): harvested, success and error rates of the world's fruits, "
        "precision, recall_vs_pass (against what the pass harvested), estimated mission "
        "time. Every row is estimated: no mission of its own ran; `checked` counts the "
        "worlds a real mission of it ran on (the next section).", "",
        "| configuration | percentile | row | harvested | success % | error % | precision % "
        "| recall_vs_pass % | time s | paper |", "|---|---|---|---|---|---|---|---|---|---|",
        "| 5:3:2 | 40 | estimated, checked on 3 | 3.0 ± 1.0 | 30.0 ± 10.0 | 5.0 | - | "
        "100.0 ± 0.0 | 86 ± 6 | best |",
        "| basic | - | estimated | 3.0 ± 1.0 | 30.0 ± 10.0 | 5.0 | - | 100.0 ± 0.0 | 86 ± 6 |  |"]


def _check_row(seed, harvested, real_harvested, seconds, real_seconds, **more) -> dict:
    return {"configuration": "RI", "percentile": 50.0, "seed": seed,
            "estimated_harvested": harvested, "real_harvested": real_harvested,
            "estimated_precision": 0.5, "real_precision": None, "estimated_recall_vs_pass": 0.3333,
            "real_recall_vs_pass": 1.0, "estimated_seconds": seconds, "real_seconds": real_seconds,
            **more}


def test_the_checks_section_line_by_line() -> None:
    assert _checks_section([]) == []
    lines = _checks_section([_check_row(1, 1.0, 2.0, 96.0, 72.0),
                             _check_row(2, 3.0, 3.0, 100.0, 110.0, real_precision=0.75)])
    # real - estimated harvested 1 and 0; time (72 - 96) / 96 = -25 % and +10 %: two runs,
    # so each one's, not a mean ± t interval
    assert lines == [
        "", "## The estimate against the real rm mission", "",
        "The real rm mission in one lane with the map's verdict alone (`--decision map`), "
        "the configuration's weights and percentile, beside its estimate from the same "
        "world's pass.", "",
        "| configuration | world | harvested est / real | precision est / real | "
        "recall_vs_pass est / real | time s est / real |", "|---|---|---|---|---|---|",
        "| RI @ 50 | 1 | 1 / 2 | 0.5 / - | 0.333 / 1 | 96 / 72 |",
        "| RI @ 50 | 2 | 3 / 3 | 0.5 / 0.75 | 0.333 / 1 | 100 / 110 |",
        "", "Real minus estimated, over these 2 runs: harvested 1.00 / 0.00 fruits, "
        "mission time -25.0 / 10.0 %."]


def _table3_row(system, sides, worlds, missing) -> dict:
    return {"system": system, "sides": sides, "worlds": worlds, "missing": missing,
            **_interval("harvested", 3.0, 2.0, 4.0), **_interval("success_rate", 0.3, 0.2, 0.4),
            **_interval("failed_attempts", 1.0), **_interval("precision", 1.0, 1.0, 1.0),
            **_interval("recall_vs_oracle", None), **_interval("collisions", 2.0, 1.0, 3.0),
            **_interval("dropped", 0.5), **_interval("foliage_contacts", None),
            **_interval("robot_seconds", 55.0, 0.0, 110.0), **_interval("compute_seconds", 12.0),
            **_interval("wall_seconds", 35.0)}


PAIRED = [{"sides": "lane", "difference": "irm - rm", "metric": "success_rate", "worlds": 3,
           **_interval("value", 0.24, 0.2, 0.28)},
          {"sides": "lane", "difference": "rm - basic", "metric": "robot_seconds",
           "worlds": 3, **_interval("value", -35.0, -40.0, -30.0)}]


def test_the_table3_section_line_by_line() -> None:
    assert _table3_section([], PAIRED) == []
    rows = [_table3_row("rm", "lane", 2, 1), _table3_row("irm", "both", 1, 0)]
    head = [
        "", "## Table 3: basic, rm, irm", "",
        "Real missions; `lane` is the paper's protocol. recall_vs_oracle: against "
        "the grasp oracle; collisions (contact events with wood, posts, crates), dropped "
        "and foliage (contact events): as the harvest report defines them "
        "(docs/experiments.md).", "",
        "The robot's time (robot s: moving, sensing, holding) is what the paper's mission time "
        "compares to; compute s is the time it stood waiting for a planner, which moves with "
        "the machine; the two sum to the mission time.", "",
        "| system | sides | worlds | harvested | success % | failed attempts | precision % "
        "| recall_vs_oracle % | collisions | dropped | foliage | robot s | compute s "
        "| wall s | paper |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        "| rm | lane | 2 (1 missing) | 3.0 ± 1.0 | 30.0 ± 10.0 | 1.0 | 100.0 ± 0.0 | - | "
        "2.0 ± 1.0 | 0.5 | - | 55 ± 55 | 12 | 35 | 58.0 %, 413.65 s, precision 1.00, "
        "recall 0.879 |",
        "| irm | both | 1 | 3.0 ± 1.0 | 30.0 ± 10.0 | 1.0 | 100.0 ± 0.0 | - | 2.0 ± 1.0 | 0.5 "
        "| - | 55 ± 55 | 12 | 35 |  |"]
    assert _table3_section(rows, []) == head
    assert _table3_section(rows, PAIRED) == [
        *head, "", "Paired differences on the same worlds:", "",
        "| sides | difference | of | worlds | mean ± 95 % (each world's, under 3) |",
        "|---|---|---|---|---|",
        "| lane | irm - rm | success_rate | 3 | 24.0 ± 4.0 points |",
        "| lane | rm - basic | robot_seconds | 3 | -35.0 ± 5.0 s |"]


def test_a_system_the_paper_does_not_name_has_no_paper_figure() -> None:
    (line,) = _table3_section([_table3_row("x", "lane", 1, 0)], [])[-1:]
    assert line.endswith(" | 55 ± 55 | 12 | 35 |  |")


def test_the_noise_section_line_by_line() -> None:
    assert _noise_section([]) == []
    assert _noise_section([
        {"figure": "harvested", "runs": 3, "mean": 4.0, "sd": 1.0, "range": 2.0},
        {"figure": "x", "runs": 2, "mean": 0.13333, "sd": None, "range": 0.1}]) == [
        "", "## Run-to-run noise", "",
        "One world's pass run 3 times (the same world and seeds):", "",
        "| figure | mean | sd | range |", "|---|---|---|---|",
        "| harvested | 4 | 1 | 2 |", "| x | 0.133 | - | 0.1 |"]
    assert _num(None) == "-" and _num(1234.5) == "1.23e+03"


def test_a_rows_interval_is_read_back_with_its_worlds() -> None:
    row = {"worlds": 4, **_interval("x", 0.5, 0.25, 0.75), **_interval("y", None)}
    assert mean_of(row, "x") == Interval(0.5, 0.25, 0.75, 4)
    assert mean_of({**_interval("x", 0.5)}, "x").n == 0
    assert mean_of(row, "y").text() == "-"


def _tables(paired=(), table3=(), table2=()) -> dict:
    return {"paired": list(paired), "table3": list(table3), "table2": list(table2)}


def test_the_verdicts_of_table3() -> None:
    both = {"sides": "both", "difference": "irm - rm", "metric": "success_rate", "worlds": 3,
            **_interval("value", 0.1, -0.1, 0.3)}
    rm_both = {**_table3_row("rm", "both", 2, 0), **_interval("precision", 0.5, 0.5, 0.5)}
    assert _verdicts(_tables([*PAIRED, both], [rm_both, _table3_row("rm", "lane", 2, 0)])) == [
        "- irm - rm (lane): 24.0 ± 4.0 points (the paper, one lane: +32): holds, the interval "
        "above zero.",
        "- irm - rm (both): 10.0 ± 20.0 points (the paper, one lane: +32): not shown.",
        "- rm - basic robot time (lane): -35.0 ± 5.0 s (the paper: 413.65 - 596.06 = "
        "-182.4 s): rm is faster, the interval below zero.",
        "- rm's precision (lane): 100.0 ± 0.0 % (the paper: 100 %)."]


def test_a_verdict_on_fewer_than_three_worlds_is_not_judged() -> None:
    two = [{**p, "worlds": 2, "value_by_world": [p["value_mean"]] * 2} for p in PAIRED]
    assert _verdicts(_tables(two)) == [
        "- irm - rm (lane): 24.0 / 24.0 points (the paper, one lane: +32): not judged on 2 "
        "worlds (fewer than 3).",
        "- rm - basic robot time (lane): -35.0 / -35.0 s (the paper: 413.65 - 596.06 = "
        "-182.4 s): not judged on 2 worlds (fewer than 3)."]


def test_an_interval_touching_zero_shows_nothing() -> None:
    touching = [{**PAIRED[0], **_interval("value", 0.1, 0.0, 0.2)},
                {**PAIRED[1], **_interval("value", -5.0, -10.0, 0.0)}]
    lines = _verdicts(_tables(touching))
    assert [line.endswith("not shown.") for line in lines] == [True, True]
    alone = [{**p, **_interval("value", p["value_mean"])} for p in PAIRED]
    assert [line.endswith("not shown.") for line in _verdicts(_tables(alone))] == [True, True]


def test_no_verdict_without_runs_and_none_of_a_precision_never_measured() -> None:
    assert _verdicts(_tables()) == ["- (no finished runs to judge)"]
    unmeasured = {**_table3_row("rm", "lane", 2, 0), **_interval("precision", None)}
    assert _verdicts(_tables(table3=[unmeasured])) == ["- (no finished runs to judge)"]


def _t2(configuration, success, precision, seconds=90.0) -> dict:
    return {"configuration": configuration, "percentile": 40.0, "seconds_mean": seconds,
            **_interval("success_rate", success), **_interval("precision", precision)}


def test_the_papers_ratio_again_the_best_trade_off() -> None:
    paper = _t2("5:3:2", 0.5, 1.0)
    assert _best_trade_off(_tables(table2=[paper, _t2("6:3:1", 0.6, 0.5)])) == [
        "- Best trade-off of Table 2 (the highest mean success with mean precision >= 98%): "
        "5:3:2 at the 40th percentile, 50.0 % success, 100.0 % precision.",
        "- 5:3:2 at the 40th percentile (the paper's best): 50.0 % success, 100.0 % "
        "precision: again the best trade-off here."]
    assert _best_trade_off(_tables()) == []


def test_with_no_precise_configuration_the_best_is_of_all() -> None:
    rows = [_t2("6:3:1", 0.6, 0.5), _t2("4:3:3", 0.3, 0.97), _t2("3:5:2", 0.9, None)]
    assert _best_trade_off(_tables(table2=rows)) == [
        "- Best trade-off of Table 2 (the highest mean success with mean precision >= 98%: "
        "none reaches it, so of all): 3:5:2 at the 40th percentile, 90.0 % success, - % "
        "precision."]


def test_the_best_is_the_most_successful_precise_one_then_the_quickest() -> None:
    rows = [_t2("6:3:1", 0.9, 0.5), _t2("3:5:2", 0.95, None), _t2("4:3:3", 0.4, 0.98, 80.0),
            _t2("2:2:6", 0.4, 0.99, 70.0), _t2("1:1:1", None, 1.0, 10.0)]
    (line,) = _best_trade_off(_tables(table2=rows))
    assert "): 2:2:6 at the 40th percentile, 40.0 % success, 99.0 % precision." in line


def _decision(fruit, ok, hi, ri, mi) -> dict:
    return {"stop": 1, "tree_id": "tree1", "side": "lane", "station": False, "fruit_id": fruit,
            "attempted": True, "outcome": "harvested" if ok else "failed", "code": None,
            "true_fruit": "t" + fruit, "in_bin": ok, "ri": ri, "mi": mi, "hi": hi, "crs": 0.0,
            "sim_seconds": 2.0}


def test_another_ratio_best_is_compared_with_the_papers_on_the_same_worlds() -> None:
    # A (HI 1, RI .5): 5:3:2 scores .65, 4:3:3 .55; B and C (RI .5, MI 1): .35 and .45.
    # At thresholds .6 and .4, 5:3:2 takes A alone, 4:3:3 takes A, B and C.
    worlds = {1: [_decision("a", True, 1, 0.5, 0), _decision("b", True, 0, 0.5, 1)],
              2: [_decision("a", True, 1, 0.5, 0), _decision("b", False, 0, 0.5, 1),
                  _decision("c", True, 0, 0.5, 1)]}
    records = [{"key": RunSpec(seed, "basic", "lane").key(CODE), "status": "done",
                "spec": RunSpec(seed, "basic", "lane").as_dict(), "wall_seconds": 1.0,
                "map": {"thresholds": {"5:3:2@40": 0.6, "4:3:3@40": 0.4}},
                "report": {"fruits": 10, "mission_seconds": 50.0, "decisions": decisions}}
               for seed, decisions in worlds.items()]
    tables = {"results": Results.of(records), "rmap": None,
              "configurations": table2_configurations(((5, 3, 2), (4, 3, 3)), (40.0,)),
              "table2": [_t2("5:3:2", 0.1, 1.0), _t2("4:3:3", 0.2, 0.99)]}
    # success 4:3:3 - 5:3:2: .2 - .1 on both worlds; precision 1 - 1 and 2/3 - 1: two worlds,
    # so each one's difference
    assert _best_trade_off(tables) == [
        "- Best trade-off of Table 2 (the highest mean success with mean precision >= 98%): "
        "4:3:3 at the 40th percentile, 20.0 % success, 99.0 % precision.",
        "- 5:3:2 at the 40th percentile (the paper's best): 10.0 % success, 100.0 % "
        "precision: not the best here (4:3:3 at the 40th percentile is: paired on the same "
        "worlds, 10.0 / 10.0 points of success and 0.0 / -33.3 of precision)."]


def test_both_intervals_holding_zero_show_no_configuration_better() -> None:
    text = "; both intervals hold zero: no configuration is shown better"
    assert _within(Interval(0.1, 0.0, 0.2, 2), Interval(0.0, -1.0, 0.0, 2)) == text
    assert _within(Interval(0.1, 0.05, 0.2, 2), Interval(0.0, -1.0, 1.0, 2)) == ""
    assert _within(Interval(0.0, -1.0, 1.0, 2), Interval(-0.1, -0.2, -0.05, 2)) == ""
    assert _within(Interval(0.0, None, None, 1), Interval(0.0, -1.0, 1.0, 2)) == ""
    assert _within(Interval(0.0, -1.0, None, 1), Interval(0.0, -1.0, 1.0, 2)) == ""


def test_every_configuration_tables_1_and_2_hold() -> None:
    assert [c.key for c in configurations_for((20.0,), ((5, 3, 2),))] == [
        "basic", "0:1:0@20", "0:0:1@20", "5:3:2@20"]


def _written(tmp_path, records) -> None:
    runs = tmp_path / RUNS_DIR
    runs.mkdir(parents=True, exist_ok=True)
    keys = {"5:3:2@40": 0.5, "0:1:0@40": 0.5, "0:0:1@40": 0.5, "0:1:0@50": 0.5}
    for record in records:
        write_record(runs / f"{record['key']}.json", record | {"map": {"thresholds": keys}})


def test_load_records_names_a_file_that_is_not_a_record(tmp_path) -> None:
    _written(tmp_path, _records()[:2])
    assert [r["spec"]["seed"] for r in load_records(tmp_path)] == [1, 2]
    (tmp_path / RUNS_DIR / "zz.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"zz\.json: not a run record"):
        load_records(tmp_path)


def test_tables_of_needs_a_finished_run(tmp_path) -> None:
    _written(tmp_path, [r for r in _records() if r["status"] != "done"])
    with pytest.raises(ValueError, match=r"runs holds no finished run"):
        tables_of(tmp_path)


def test_without_passes_there_is_no_estimate(tmp_path) -> None:
    _written(tmp_path, [r for r in _records() if r["spec"]["system"] == "rm"
                        and r["spec"]["role"] == "table3"])
    tables = tables_of(tmp_path, percentiles=(40.0,), ratios=((5, 3, 2),))
    assert tables["table1"] == [] and tables["table2"] == []
    assert [(r["system"], r["worlds"]) for r in tables["table3"]] == [("rm", 2)]


def test_tables_of_every_table_and_the_noise_of_the_papers_ratio(tmp_path) -> None:
    _written(tmp_path, _records())
    rmap = object()
    tables = tables_of(tmp_path, percentiles=(40.0,), ratios=((5, 3, 2),), rmap=rmap)
    assert tables["rmap"] is rmap and [c.key for c in tables["configurations"]] == ["5:3:2@40"]
    assert [r["configuration"] for r in tables["table1"]] == ["basic", "RI", "MI"]
    assert [r["configuration"] for r in tables["table2"]] == ["5:3:2"]
    assert [r["seed"] for r in tables["checks"]] == [1]
    assert tables["noise"][-1]["figure"] == "estimated success 5:3:2@40"
    assert len(tables["paired"]) == 5 and len(tables["per_tree"]) == 3
    assert len(tables["table3_worlds"]) == 6 and len(tables["table3"]) == 4


def test_the_reports_head_and_plots(tmp_path) -> None:
    _written(tmp_path, _records())
    tables = tables_of(tmp_path, percentiles=(40.0,), ratios=((5, 3, 2),))
    plots = [tmp_path / "plots" / "table1.png"]
    text = _markdown(tables["results"], tables, plots, tmp_path, 120.0)
    missing = sorted(r["key"] for r in _records() if r["status"] == "missing")
    # 10 finished records (the first world's pass counted once), 470 s of runs
    assert text.splitlines()[:6] == [
        "# Experiment report", "",
        f"Worlds (seeds): 1, 2. Runs finished: 10; missing (crashed twice): 2 "
        f"({missing[0]}, {missing[1]}). Code: {CODE}.",
        "A rate (success, error, precision, recall) is pooled over the worlds' fruits: "
        "successes / trials summed, with its 95 % Wilson score interval in brackets. A count "
        "or a time is the mean over the worlds ± the half width of its 95 % Student's t "
        "interval; with fewer than 3 worlds, each world's value (a / b).",
        "Seeds 1, 2 were used for tuning (evaluation/tuning_worlds.py): figures on them are "
        "not held out.",
        "The runs' wall time summed: 7.8 min; the sweep that finished them: 2.0 min."]
    assert text.endswith("\n\n## Plots\n\n![table1](plots/table1.png)\n")
    assert "\n\n## What holds and what does not\n\n- irm - rm (lane): " in text
    assert "\n\nPaired differences on the same worlds:\n" in text
    for title in ("## Table 1: basic, and one index alone", "## Table 2: composite ratios HI:RI:MI",
                  "## The estimate against the real rm mission", "## Table 3: basic, rm, irm",
                  "## Run-to-run noise", "## What holds and what does not"):
        assert f"\n{title}\n" in text
    quiet = _markdown(tables["results"], tables, [], tmp_path, None)
    assert "\nThe runs' wall time summed: 7.8 min.\n" in quiet


def test_the_head_names_every_code_and_no_missing_run(tmp_path) -> None:
    records = [r for r in _records() if r["status"] == "done"]
    records[0] = {**records[0], "code": "b" * 40}
    _written(tmp_path, records)
    tables = tables_of(tmp_path, percentiles=(40.0,), ratios=((5, 3, 2),))
    head = _markdown(tables["results"], tables, [], tmp_path, 150.0).splitlines()
    assert head[2] == (f"Worlds (seeds): 1, 2. Runs finished: 10; missing (crashed twice): 0. "
                       f"Code: {'b' * 40}, {CODE}.")
    assert head[5] == "The runs' wall time summed: 7.8 min; the sweep that finished them: 2.5 min."


def test_build_report_writes_the_tables_it_has_and_asks_the_map(tmp_path, monkeypatch) -> None:
    from evaluation.experiment import report

    class Map:  # reachable RI 0.2, 0.4, 0.6, 0.8: every percentile's threshold from here
        arrays = {"ri": np.array([0.0, 0.2, 0.4, 0.6, 0.8]), "mi": np.zeros(5),
                  "hi": np.zeros(5), "crs": np.zeros(5)}

    drawn = []
    monkeypatch.setattr(report, "write_plots", lambda out, tables: drawn.append(out) or [])
    _written(tmp_path, _records())
    tables = report.build_report(tmp_path, percentiles=(30.0,), ratios=((5, 3, 2),),
                                 rmap=Map(), wall_seconds=90.0)
    assert drawn == [tmp_path / "plots"]
    assert [r["percentile"] for r in tables["table2"]] == [30.0]
    text = (tmp_path / "report.md").read_text()
    assert "; the sweep that finished them: 1.5 min.\n" in text
    # no 5:3:2 at 40 here: no noise estimate, but the noise of the pass's figures
    assert sorted(p.name for p in tmp_path.glob("*.csv")) == [
        "checks.csv", "noise.csv", "paired.csv", "per_tree.csv", "table1.csv", "table2.csv",
        "table3.csv"]
    only_missions = tmp_path / "missions"
    _written(only_missions, [r for r in _records() if r["spec"]["system"] == "rm"
                             and r["spec"]["role"] == "table3"])
    report.build_report(only_missions, percentiles=(30.0,), ratios=((5, 3, 2),))
    # rm alone: no pair to difference, no pass, no check, no noise
    assert sorted(p.name for p in only_missions.glob("*.csv")) == ["per_tree.csv", "table3.csv"]


def test_a_precision_on_the_bar_is_precise_and_a_tie_goes_to_the_quicker() -> None:
    (line,) = _best_trade_off(_tables(table2=[_t2("6:3:1", 0.5, 0.98), _t2("4:3:3", 0.4, 1.0)]))
    assert ": 6:3:1 at the 40th percentile" in line
    (line,) = _best_trade_off(_tables(table2=[_t2("6:3:1", 0.5, 1.0, 0.5),
                                              _t2("4:3:3", 0.5, 1.0, None)]))
    assert ": 4:3:3 at the 40th percentile" in line  # no time counts as none spent


def _spanning(thresholds: dict, rmap=None) -> dict:
    # A (HI 1, RI .5) both take; B kinds (RI .5, MI 1) 4:3:3 alone. World 1: A ok, B failed:
    # success +0, precision 1/2 - 1. World 2: A ok; B ok, failed, failed: +0.1, 2/4 - 1.
    worlds = {1: [_decision("a", True, 1, 0.5, 0), _decision("b", False, 0, 0.5, 1)],
              2: [_decision("a", True, 1, 0.5, 0), _decision("b", True, 0, 0.5, 1),
                  _decision("c", False, 0, 0.5, 1), _decision("d", False, 0, 0.5, 1)]}
    records = [{"key": RunSpec(seed, "basic", "lane").key(CODE), "status": "done",
                "spec": RunSpec(seed, "basic", "lane").as_dict(), "wall_seconds": 1.0,
                "map": {"thresholds": thresholds},
                "report": {"fruits": 10, "mission_seconds": 50.0, "decisions": decisions}}
               for seed, decisions in worlds.items()]
    return {"results": Results.of(records), "rmap": rmap,
            "configurations": table2_configurations(((5, 3, 2), (4, 3, 3)), (40.0,)),
            "table2": [_t2("5:3:2", 0.1, 1.0), _t2("4:3:3", 0.15, 0.99)]}


def test_a_success_interval_holding_zero_alone_is_not_both() -> None:
    # success +0 and +0.1: its t interval (5.0 ± 100 t / 20) holds zero; precision -0.5
    # twice: -50 ± 0 does not. Two worlds: each one's difference shown
    lines = _best_trade_off(_spanning({"5:3:2@40": 0.6, "4:3:3@40": 0.4}))
    assert lines[1].endswith("(4:3:3 at the 40th percentile is: paired on the same worlds, "
                             "0.0 / 10.0 points of success and -50.0 / -50.0 of precision).")


def test_the_best_trade_offs_comparison_asks_the_map_for_a_threshold_not_recorded() -> None:
    class Map:  # one reachable voxel, RI 1 and MI 1/3: its 4:3:3 score 0.4 is every percentile
        arrays = {"ri": np.array([1.0]), "mi": np.array([1 / 3]), "hi": np.zeros(1),
                  "crs": np.zeros(1)}

    lines = _best_trade_off(_spanning({"5:3:2@40": 0.6}, Map()))
    assert "paired on the same worlds, 0.0 / 10.0 points of success" in lines[1]


def test_tables_of_asks_the_map_for_every_threshold_not_recorded(tmp_path) -> None:
    from tests.unit.evaluation.experiment.test_tables import _Map

    runs = tmp_path / RUNS_DIR
    runs.mkdir()
    for record in _records():
        write_record(runs / f"{record['key']}.json", {k: v for k, v in record.items()
                                                       if k != "map"})
    tables = tables_of(tmp_path, percentiles=(40.0,), ratios=((5, 3, 2),), rmap=_Map())
    # the reachable voxels score 0.3 RI under 5:3:2 (0.06 .. 0.24): the 40th percentile
    # 0.132; RI alone 0.44; MI alone 0 (every MI is 0)
    assert [r["configuration"] for r in tables["table1"]] == ["basic", "RI", "MI"]
    assert tables["table1"][1]["harvested_mean"] == 1.5  # a and c; a and b, as at 0.5
    assert [r["seed"] for r in tables["checks"]] == [1]
    assert tables["noise"][-1]["figure"] == "estimated success 5:3:2@40"
    assert tables["table2"][0]["worlds"] == 2
