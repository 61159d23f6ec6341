"""The experiment's tables from its run records: Table 1 (basic, RI alone, MI alone at
percentiles) and Table 2 (ratios at percentiles) classified from the passes, Table 3 from the
real missions, the paired differences, per-tree figures, the check of the estimate against
real rm missions, and the run-to-run noise. A rate is pooled over the worlds' fruits with its
Wilson interval; a count or a time is a mean over the worlds with its 95 % t interval
(`stats`)."""

from __future__ import annotations

import csv
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from evaluation.experiment.classify import Configuration, classify, ratio_label, real_row
from evaluation.experiment.plan import (
    PERCENTILES,
    SIDES,
    SYSTEMS,
    TABLE1_INDICES,
    TABLE2_RATIOS,
    RunSpec,
)
from evaluation.experiment.stats import mean_interval, noise, paired_difference, pooled_rate
from services.harvest.reach.criterion import MapCriterion, Weights

ESTIMATE_METRICS = ("harvested", "success_rate", "failed_attempts", "error_rate", "precision",
                    "recall_vs_pass", "seconds")
TABLE3_METRICS = ("harvested", "success_rate", "failed_attempts", "error_rate", "precision",
                  "recall_vs_oracle", "collisions", "dropped", "foliage_contacts",
                  "robot_seconds", "compute_seconds", "mission_seconds",
                  "wall_seconds")
# each rate's (successes, trials) in one world's row, the counts its pooled interval sums
RATE_COUNTS = {
    "success_rate": ("harvested", "fruits"), "error_rate": ("failed_attempts", "fruits"),
    "precision": ("hits", "attempts"), "recall_vs_pass": ("harvested", "positives"),
    "recall_vs_oracle": ("oracle_harvested", "oracle_positives")}
COUNT_FIELDS = ("fruits", "attempts", "oracle_harvested", "oracle_positives")  # Table 3's


def table1_configurations(percentiles=PERCENTILES) -> list[Configuration]:
    return [Configuration("basic")] + [
        Configuration(name, MapCriterion(weights, p))
        for name, weights in TABLE1_INDICES.items() for p in percentiles]


def table2_configurations(ratios=TABLE2_RATIOS, percentiles=PERCENTILES) -> list[Configuration]:
    return [Configuration(ratio_label(w), MapCriterion(_floats(w), p))
            for w in ratios for p in percentiles]


def _floats(weights) -> Weights:
    hi, ri, mi = (float(w) for w in weights)
    return hi, ri, mi


def check_configuration(weights: Weights, percentile: float) -> Configuration:
    label = next((name for name, w in TABLE1_INDICES.items() if tuple(w) == tuple(weights)),
                 ratio_label(weights))
    return Configuration(label, MapCriterion(_floats(weights), percentile))


@dataclass
class Results:
    """The run records sorted by what they are for."""

    passes: dict[int, dict] = field(default_factory=dict)  # seed -> record
    replicates: list[dict] = field(default_factory=list)  # the noise world's passes
    missions: dict[tuple[str, str], dict[int, dict]] = field(
        default_factory=lambda: defaultdict(dict))  # (system, sides) -> seed -> record
    checks: dict[tuple, dict[int, dict]] = field(default_factory=lambda: defaultdict(dict))
    missing: list[dict] = field(default_factory=list)

    @classmethod
    def of(cls, records: list[dict]) -> Results:
        results = cls()
        for record in sorted(records, key=lambda r: r["key"]):
            if record.get("status") != "done":
                results.missing.append(record)
                continue
            spec = RunSpec.from_dict(record["spec"])
            if spec.role == "check":
                results.checks[(spec.weights, spec.percentile)][spec.seed] = record
            elif spec.role == "noise":
                results.replicates.append(record)
            else:
                results.missions[(spec.system, spec.sides)][spec.seed] = record
                if spec.is_pass:
                    results.passes[spec.seed] = record
        if results.replicates:
            first = RunSpec.from_dict(results.replicates[0]["spec"]).seed
            if first in results.passes:  # its pass may have crashed twice: missing
                results.replicates.insert(0, results.passes[first])
        return results

    @property
    def seeds(self) -> list[int]:
        return sorted({s for runs in self.missions.values() for s in runs} | set(self.passes))


def _threshold(record: dict, configuration: Configuration, rmap) -> float | None:
    if configuration.criterion is None:
        return None
    recorded = record.get("map", {}).get("thresholds", {})
    if configuration.key in recorded:
        return recorded[configuration.key]
    if rmap is None:
        raise ValueError(f"{record['key']} has no threshold for {configuration.key}: give the "
                         "map it was run with")
    return configuration.criterion.threshold(rmap)


def estimated_rows(results: Results, configurations: list[Configuration], rmap=None
                   ) -> list[dict]:
    """One row a configuration: each figure's mean and interval over the passes' worlds,
    marked estimated (classified from the passes, no mission of its own), with the worlds a
    real mission checked it on."""
    checked = {check_configuration(*pair).key: len(runs) for pair, runs in results.checks.items()}
    rows = []
    for configuration in configurations:
        per_world = list(estimated_by_world(results, configuration, rmap).values())
        rows.append(_summary({"configuration": configuration.label,
                              "percentile": configuration.percentile, "estimated": True,
                              "checked_worlds": checked.get(configuration.key, 0)}, per_world,
                             ESTIMATE_METRICS, extra={"selected_unattempted": sum(
                                 w["selected_unattempted"] for w in per_world)}))
    return rows


def estimated_by_world(results: Results, configuration: Configuration, rmap=None
                       ) -> dict[int, dict]:
    """The configuration's row on each world's pass (seed -> row)."""
    return {seed: classify(r["report"], configuration, _threshold(r, configuration, rmap))
            for seed, r in sorted(results.passes.items())}


def best_against(results: Results, best: Configuration, other: Configuration,
                 rmap=None) -> dict:
    """`best - other` on the same worlds' passes: success rate and precision, paired."""
    a, b = (estimated_by_world(results, c, rmap) for c in (best, other))
    return {metric: paired_difference({w: r[metric] for w, r in a.items()},
                                      {w: r[metric] for w, r in b.items()})
            for metric in ("success_rate", "precision")}


def table3_rows(results: Results) -> list[dict]:
    rows = []
    for (system, sides), runs in sorted(results.missions.items(),
                                        key=lambda kv: (SIDES.index(kv[0][1]),
                                                        SYSTEMS.index(kv[0][0]))):
        per_world = [{**{m: r["report"].get(m) for m in (*TABLE3_METRICS, *COUNT_FIELDS)},
                      "hits": _hits(r["report"]), "wall_seconds": r["wall_seconds"]}
                     for r in runs.values()]
        missing = [m["spec"]["seed"] for m in results.missing
                   if (m["spec"]["system"], m["spec"]["sides"]) == (system, sides)
                   and m["spec"].get("role") == "table3"]
        rows.append(_summary({"system": system, "sides": sides}, per_world, TABLE3_METRICS,
                             extra={"missing": len(missing)}))
    return rows


def paired_rows(results: Results) -> list[dict]:
    """irm - basic and irm - rm harvest, rm - basic time: on the worlds both ran. The time is
    the robot's (`robot_seconds`), which the paper's mission time is: the planners' wall time
    moves with the machine."""
    def by_world(system: str, sides: str, metric: str) -> dict:
        return {seed: r["report"].get(metric)
                for seed, r in results.missions.get((system, sides), {}).items()}

    rows = []
    for sides in ("lane", "both"):
        for a, b, metric in (("irm", "basic", "success_rate"), ("irm", "rm", "success_rate"),
                             ("rm", "basic", "success_rate"), ("rm", "basic", "robot_seconds"),
                             ("irm", "basic", "robot_seconds")):
            difference = paired_difference(by_world(a, sides, metric), by_world(b, sides, metric))
            if difference.n:
                rows.append({"sides": sides, "difference": f"{a} - {b}", "metric": metric,
                             "worlds": difference.n, **difference.as_dict("value")})
    return rows


def per_tree_rows(results: Results) -> list[dict]:
    rows = []
    for (system, sides), runs in sorted(results.missions.items()):
        trees = sorted({t for r in runs.values() for t in r["report"].get("per_tree", {})})
        for tree in trees:
            values = [r["report"]["per_tree"][tree]["harvested"] for r in runs.values()
                      if tree in r["report"].get("per_tree", {})]
            fruits = [r["report"]["per_tree"][tree]["fruits"] for r in runs.values()
                      if tree in r["report"].get("per_tree", {})]
            rows.append({"system": system, "sides": sides, "tree": tree,
                         **mean_interval(values).as_dict("harvested"),
                         "fruits_mean": round(sum(fruits) / len(fruits), 2)})
    return rows


def check_rows(results: Results, rmap=None) -> list[dict]:
    """The estimate from the pass beside the real rm mission, world by world."""
    rows = []
    for (weights, percentile), runs in sorted(results.checks.items()):
        configuration = check_configuration(weights, percentile)
        for seed, record in sorted(runs.items()):
            if seed not in results.passes:
                continue
            passed = results.passes[seed]
            estimate = classify(passed["report"], configuration,
                                _threshold(passed, configuration, rmap))
            real = real_row(record["report"], passed["report"], configuration.label,
                            percentile)
            rows.append({"configuration": configuration.label, "percentile": percentile,
                         "seed": seed, **{f"estimated_{m}": _round(estimate[m])
                                          for m in ESTIMATE_METRICS},
                         **{f"real_{m}": _round(real[m]) for m in ESTIMATE_METRICS}})
    return rows


def noise_rows(results: Results, configurations: list[Configuration], rmap=None) -> list[dict]:
    """The same world's pass run three times: the spread of its figures and of the estimates."""
    if len(results.replicates) < 2:
        return []
    rows = [{"figure": m, **noise([r["report"][m] for r in results.replicates])}
            for m in ("harvested", "success_rate", "failed_attempts", "mission_seconds")]
    rows.append({"figure": "wall_seconds",
                 **noise([r["wall_seconds"] for r in results.replicates])})
    for configuration in configurations:
        values = [classify(r["report"], configuration,
                           _threshold(r, configuration, rmap))["success_rate"]
                  for r in results.replicates]
        rows.append({"figure": f"estimated success {configuration.key}", **noise(values)})
    return rows


def _summary(head: dict, per_world: list[dict], metrics, extra: dict) -> dict:
    row = {**head, "worlds": len(per_world)}
    for metric in metrics:
        if metric in RATE_COUNTS:
            summary = pooled_rate([rate_counts(w, metric) for w in per_world])
        else:
            summary = mean_interval([w.get(metric) for w in per_world])
        row |= summary.as_dict(metric)
    return row | extra


def rate_counts(world: dict, rate: str) -> tuple[int, int] | None:
    """`rate`'s (successes, trials) in one world's row; None where it has no such rate (no
    oracle, no attempt) or a record from before the counts were kept."""
    successes, trials = RATE_COUNTS[rate]
    if world.get(rate) is None or world.get(successes) is None or world.get(trials) is None:
        return None
    return int(world[successes]), int(world[trials])


def _hits(report: dict) -> int | None:
    """A mission's attempts that harvested: the ones that did not fail."""
    if report.get("attempts") is None:
        return None
    return int(report["attempts"]) - int(report["failed_attempts"])


def _round(value):
    return None if value is None else round(float(value), 4)


def write_csv(path: Path, rows: list[dict]) -> Path:
    columns = list(dict.fromkeys(k for row in rows for k in row))
    with Path(path).open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    return Path(path)


def table3_world_rows(results: Results) -> list[dict]:
    """Each Table 3 mission, world by world."""
    return [{"system": system, "sides": sides, "seed": seed,
             "success_rate": r["report"]["success_rate"],
             "mission_seconds": r["report"]["mission_seconds"],
             "robot_seconds": r["report"].get("robot_seconds"),
             "compute_seconds": r["report"].get("compute_seconds")}
            for (system, sides), runs in sorted(results.missions.items())
            for seed, r in sorted(runs.items())]
