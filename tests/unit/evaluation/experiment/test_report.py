"""The report, CSVs and plots rebuilt from run records alone (made here: two worlds, every
Table 3 mission, the checks, the noise runs, one run missing)."""

from __future__ import annotations

import csv
import json

import pytest

from evaluation.experiment.plan import RunSpec, plan_runs
from evaluation.experiment.report import build_report, configurations_for
from evaluation.experiment.sweep import RUNS_DIR, write_record
from evaluation.experiment.tables import Results, check_rows, table3_rows

CODE = "e" * 40
HARVESTED = {"basic": 30, "rm": 28, "irm": 40}


def _report(spec: RunSpec) -> dict:
    harvested = HARVESTED[spec.system] + spec.seed + (2 if spec.sides == "both" else 0)
    decisions = [{"stop": 1, "tree_id": "tree1", "side": "lane", "station": False,
                  "fruit_id": f"p{i}", "attempted": True,
                  "outcome": "harvested" if i < harvested else "failed", "code": None,
                  "true_fruit": f"t{i}", "in_bin": i < harvested, "ri": i / 40,
                  "mi": 0.5, "hi": 1 - i / 40, "crs": 0.5, "sim_seconds": 2.0}
                 for i in range(harvested + 2)]
    return {"fruits": 50, "harvested": harvested, "attempts": harvested + 2,
            "success_rate": harvested / 50, "failed_attempts": 2, "error_rate": 0.04,
            "precision": harvested / (harvested + 2), "recall_vs_oracle": 0.9,
            "mission_seconds": 300.0 + 5 * harvested, "robot_seconds": 290.0 + 5 * harvested,
            "compute_seconds": 10.0, "decisions": decisions,
            "per_tree": {"tree1": {"harvested": harvested, "fruits": 50}}}


GRID = ((20.0, 40.0), ((5, 3, 2),))  # percentiles, ratios


@pytest.fixture
def experiment(tmp_path):
    runs = tmp_path / RUNS_DIR
    runs.mkdir()
    thresholds = {c.key: 0.3 for c in configurations_for(*GRID)}
    specs = plan_runs({1, 2, 3}, [1, 2], percentiles=GRID[0], ratios=GRID[1])
    for spec in specs[:-1]:
        write_record(runs / f"{spec.key(CODE)}.json", {
            "key": spec.key(CODE), "spec": spec.as_dict(), "code": CODE, "status": "done",
            "wall_seconds": 60.0, "report": _report(spec), "map": {"thresholds": thresholds}})
    lost = specs[-1]
    write_record(runs / f"{lost.key(CODE)}.json", {
        "key": lost.key(CODE), "spec": lost.as_dict(), "code": CODE, "status": "missing",
        "error": "exit 1: it fell over"})
    return tmp_path, lost


def test_the_report_and_every_file_are_rebuilt_from_the_runs_alone(experiment) -> None:
    out, lost = experiment
    build_report(out, percentiles=(20.0, 40.0), ratios=((5, 3, 2),))
    for name in ("table1.csv", "table2.csv", "table3.csv", "report.md", "plots/table1.png",
                 "plots/table2.png", "plots/table3.png", "plots/success_time.png",
                 "plots/per_tree.png"):
        assert (out / name).stat().st_size > 0, name
    report = (out / "report.md").read_text()
    assert lost.key(CODE) in report and "missing (crashed twice): 1" in report
    with (out / "table3.csv").open() as handle:
        rows = {(r["system"], r["sides"]): r for r in csv.DictReader(handle)}
    # irm lane harvested 41 and 42 on seeds 1 and 2: mean 41.5
    assert float(rows[("irm", "lane")]["harvested_mean"]) == pytest.approx(41.5)
    # irm - rm in the lane: 41 - 29 and 42 - 30 fruits of 50, 24 points on both worlds, each
    # shown; two worlds are too few to judge
    assert ("irm - rm (lane): 24.0 / 24.0 points (the paper, one lane: +32): not judged on 2 "
            "worlds (fewer than 3).") in report
    # irm's success pooled: 41 + 42 of 100 fruits, with Wilson's bounds
    assert float(rows[("irm", "lane")]["success_rate_mean"]) == pytest.approx(0.83)
    assert float(rows[("irm", "lane")]["success_rate_trials"]) == 100


def test_a_configuration_without_a_recorded_threshold_needs_the_map(experiment) -> None:
    out, _ = experiment
    with pytest.raises(ValueError, match=r"no threshold for .*@60: give the map"):
        build_report(out, percentiles=(60.0,), ratios=((5, 3, 2),))


def test_the_missing_run_is_counted_not_dropped(experiment) -> None:
    out, lost = experiment
    records = [json.loads(p.read_text()) for p in (out / RUNS_DIR).glob("*.json")]
    rows = {(r["system"], r["sides"]): r for r in table3_rows(Results.of(records))}
    assert rows[(lost.system, lost.sides)]["missing"] == 1
    assert rows[(lost.system, lost.sides)]["worlds"] == 1


def test_the_check_puts_the_estimate_beside_the_real_mission(experiment) -> None:
    out, _ = experiment
    records = [json.loads(p.read_text()) for p in (out / RUNS_DIR).glob("*.json")]
    rows = check_rows(Results.of(records))
    # the grid has six configurations (RI, MI, 5:3:2 at 20 and 40): every one checked
    assert {(r["configuration"], r["percentile"], r["seed"]) for r in rows} == {
        (c, p, s) for c in ("RI", "MI", "5:3:2") for p in GRID[0] for s in (1, 2)}
    assert all(r["real_harvested"] == 28 + r["seed"] for r in rows)  # rm's scripted figure
