"""`report.md`, the CSVs and the plots of an experiment, rebuilt from its run records alone
(`runs/`): each table beside the figures the paper's text gives (our copy lost the tables'
cells; what its text states is quoted), and what holds and what does not."""

from __future__ import annotations

import json
from pathlib import Path

from evaluation.experiment.classify import Configuration
from evaluation.experiment.plan import PERCENTILES, TABLE2_RATIOS
from evaluation.experiment.plots import write_plots
from evaluation.experiment.stats import MIN_WORLDS, Interval, mean_interval
from evaluation.experiment.sweep import RUNS_DIR
from evaluation.experiment.tables import (
    Results,
    best_against,
    check_rows,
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
from evaluation.tuning_worlds import not_held_out_note

# What the paper's text states of its tables (section 5; the cells themselves are lost)
PAPER_TABLE1 = {("basic", None): "66.0 % success, 28.0 % error", ("RI", 50.0): "50.0 %, 0 % error",
                ("RI", 20.0): "66.0 %, precision lower", ("MI", 50.0): "18.0 %"}
PAPER_TABLE2 = {("5:3:2", 40.0): "best: high success and precision, 0 % error"}
PAPER_TABLE3 = {"basic": "66.0 %, 596.06 s", "rm": "58.0 %, 413.65 s, precision 1.00, "
                "recall 0.879", "irm": "90 %"}
CSV_TABLES = ("table1", "table2", "table3", "paired", "per_tree", "checks", "noise")
PRECISION_BAR = 0.98  # "high precision": the trade-off's precision bar (the paper's rm: 1.00)


def load_records(out: Path) -> list[dict]:
    records = []
    for path in sorted((Path(out) / RUNS_DIR).glob("*.json")):
        try:
            records.append(json.loads(path.read_text()))
        except ValueError as exc:
            raise ValueError(f"{path}: not a run record ({exc})") from exc
    return records


def tables_of(out: Path, percentiles=PERCENTILES, ratios=TABLE2_RATIOS, rmap=None
              ) -> dict:
    """Every table of the experiment in `out`, from its run records."""
    results = Results.of(load_records(out))
    if not results.passes and not results.missions:
        raise ValueError(f"{Path(out) / RUNS_DIR} holds no finished run")
    table1, table2 = (table1_configurations(percentiles),
                      table2_configurations(ratios, percentiles))
    estimate = bool(results.passes)
    return {
        "results": results, "rmap": rmap, "configurations": table2,
        "table1": estimated_rows(results, table1, rmap) if estimate else [],
        "table2": estimated_rows(results, table2, rmap) if estimate else [],
        "table3": table3_rows(results), "paired": paired_rows(results),
        "per_tree": per_tree_rows(results), "checks": check_rows(results, rmap),
        "noise": noise_rows(results, [c for c in table2 if c.key == "5:3:2@40"], rmap),
        "table3_worlds": table3_world_rows(results),
    }


def build_report(out: Path, percentiles=PERCENTILES, ratios=TABLE2_RATIOS, rmap=None,
                 wall_seconds: float | None = None) -> dict:
    """Write the CSVs, report.md and the PNGs into `out`; returns the tables."""
    out = Path(out)
    tables = tables_of(out, percentiles, ratios, rmap)
    for name in CSV_TABLES:
        if tables[name]:
            write_csv(out / f"{name}.csv", tables[name])
    plots = write_plots(out / "plots", tables)
    (out / "report.md").write_text(_markdown(tables["results"], tables, plots, out,
                                             wall_seconds))
    return tables


def _markdown(results: Results, tables: dict, plots: list[Path], out: Path,
              wall_seconds: float | None) -> str:
    done = len(_all_records(results))
    codes = sorted({r["code"] for r in _all_records(results)})
    lines = ["# Experiment report", "",
             f"Worlds (seeds): {', '.join(map(str, results.seeds))}. Runs finished: {done}; "
             f"missing (crashed twice): {len(results.missing)}"
             + (" (" + ", ".join(m["key"] for m in results.missing) + ")"
                if results.missing else "") + f". Code: {', '.join(codes)}.",
             "A rate (success, error, precision, recall) is pooled over the worlds' fruits: "
             "successes / trials summed, with its 95 % Wilson score interval in brackets. A "
             "count or a time is the mean over the worlds ± the half width of its 95 % "
             f"Student's t interval; with fewer than {MIN_WORLDS} worlds, each world's value "
             "(a / b)."]
    note = not_held_out_note(results.seeds)
    lines.append(note or "No seed here was used for tuning (evaluation/tuning_worlds.py): the "
                         "figures are held out.")
    run_seconds = sum(r["wall_seconds"] for r in _all_records(results))
    lines.append(f"The runs' wall time summed: {run_seconds / 60:.1f} min"
                 + ("" if wall_seconds is None else
                    f"; the sweep that finished them: {wall_seconds / 60:.1f} min") + ".")
    lines += _estimate_section("Table 1: basic, and one index alone", tables["table1"],
                               PAPER_TABLE1)
    lines += _estimate_section("Table 2: composite ratios HI:RI:MI", tables["table2"],
                               PAPER_TABLE2)
    lines += _checks_section(tables["checks"])
    lines += _table3_section(tables["table3"], tables["paired"])
    lines += _noise_section(tables["noise"])
    lines += ["", "## What holds and what does not", "", *_verdicts(tables)]
    lines += ["", "## Plots", ""] + [f"![{p.stem}]({p.relative_to(out)})" for p in plots]
    return "\n".join(lines) + "\n"


def _all_records(results: Results) -> list[dict]:
    records = {r["key"]: r for runs in (*results.missions.values(), *results.checks.values())
               for r in runs.values()}
    records |= {r["key"]: r for r in results.replicates}
    return list(records.values())


def _pct(row: dict, metric: str) -> str:
    return mean_of(row, metric).text(100)


def mean_of(row: dict, metric: str) -> Interval:
    """The interval a table row's columns hold (`Interval.as_dict`'s)."""
    return Interval(row[f"{metric}_mean"] if row[f"{metric}_mean"] is not None
                    else float("nan"), row[f"{metric}_low"], row[f"{metric}_high"],
                    row.get("worlds", 0), tuple(row.get(f"{metric}_by_world") or ()),
                    row.get(f"{metric}_trials"), row.get(f"{metric}_successes"))


def _estimate_section(title: str, rows: list[dict], paper: dict) -> list[str]:
    if not rows:
        return []
    lines = ["", f"## {title}", "",
             "Classified from each world's exhaustive pass (basic in the lane alone; "
             "docs/experiments.md): harvested, success and error rates of the world's fruits, "
             "precision, recall_vs_pass (against what the pass harvested), estimated mission "
             "time. Every row is estimated: no mission of its own ran; `checked` counts the "
             "worlds a real mission of it ran on (the next section).", "",
             "| configuration | percentile | row | harvested | success % | error % | precision % "
             "| recall_vs_pass % | time s | paper |", "|---" * 10 + "|"]
    for r in rows:
        percentile = "-" if r["percentile"] is None else f"{r['percentile']:g}"
        lines.append(
            f"| {r['configuration']} | {percentile} | {_estimated(r)} | "
            f"{mean_of(r, 'harvested').text()} | "
            f"{_pct(r, 'success_rate')} | {_pct(r, 'error_rate')} | {_pct(r, 'precision')} | "
            f"{_pct(r, 'recall_vs_pass')} | {mean_of(r, 'seconds').text(digits=0)} | "
            f"{paper.get((r['configuration'], r['percentile']), '')} |")
    return lines


def _estimated(row: dict) -> str:
    checked = row.get("checked_worlds", 0)
    return f"estimated, checked on {checked}" if checked else "estimated"


def _checks_section(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    lines = ["", "## The estimate against the real rm mission", "",
             "The real rm mission in one lane with the map's verdict alone (`--decision map`), "
             "the configuration's weights and percentile, beside its estimate from the same "
             "world's pass.", "",
             "| configuration | world | harvested est / real | precision est / real | "
             "recall_vs_pass est / real | time s est / real |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['configuration']} @ {r['percentile']:g} | {r['seed']} | "
            f"{r['estimated_harvested']:.0f} / {r['real_harvested']:.0f} | "
            f"{_num(r['estimated_precision'])} / {_num(r['real_precision'])} | "
            f"{_num(r['estimated_recall_vs_pass'])} / {_num(r['real_recall_vs_pass'])} | "
            f"{r['estimated_seconds']:.0f} / {r['real_seconds']:.0f} |")
    harvested = mean_interval([r["real_harvested"] - r["estimated_harvested"] for r in rows])
    seconds = mean_interval([(r["real_seconds"] - r["estimated_seconds"])
                             / r["estimated_seconds"] for r in rows])
    lines += ["", f"Real minus estimated, over these {len(rows)} runs: harvested "
                  f"{harvested.text(digits=2)} fruits, mission time {seconds.text(100)} %."]
    return lines


def _table3_section(rows: list[dict], paired: list[dict]) -> list[str]:
    if not rows:
        return []
    lines = ["", "## Table 3: basic, rm, irm", "",
             "Real missions; `lane` is the paper's protocol. recall_vs_oracle: against "
             "the grasp oracle; collisions (contact events with wood, posts, crates), dropped "
             "and foliage (contact events): as the harvest report defines them "
             "(docs/experiments.md).", "",
             "The robot's time (robot s: moving, sensing, holding) is what the paper's mission "
             "time compares to; compute s is the time it stood waiting for a planner, which "
             "moves with the machine; the two sum to the mission time.", "",
             "| system | sides | worlds | harvested | success % | failed attempts | precision % "
             "| recall_vs_oracle % | collisions | dropped | foliage | robot s | compute s "
             "| wall s | paper |", "|---" * 15 + "|"]
    for r in rows:
        missing = f" ({r['missing']} missing)" if r["missing"] else ""
        lines.append(
            f"| {r['system']} | {r['sides']} | {r['worlds']}{missing} | "
            f"{mean_of(r, 'harvested').text()} | {_pct(r, 'success_rate')} | "
            f"{mean_of(r, 'failed_attempts').text()} | {_pct(r, 'precision')} | "
            f"{_pct(r, 'recall_vs_oracle')} | {mean_of(r, 'collisions').text()} | "
            f"{mean_of(r, 'dropped').text()} | {mean_of(r, 'foliage_contacts').text()} | "
            f"{mean_of(r, 'robot_seconds').text(digits=0)} | "
            f"{mean_of(r, 'compute_seconds').text(digits=0)} | "
            f"{mean_of(r, 'wall_seconds').text(digits=0)} | "
            f"{PAPER_TABLE3.get(r['system'], '') if r['sides'] == 'lane' else ''} |")
    if paired:
        lines += ["", "Paired differences on the same worlds:", "",
                  f"| sides | difference | of | worlds | mean ± 95 % (each world's, under "
                  f"{MIN_WORLDS}) |", "|---|---|---|---|---|"]
        for p in paired:
            scale, unit = (100, " points") if p["metric"] == "success_rate" else (1, " s")
            lines.append(f"| {p['sides']} | {p['difference']} | {p['metric']} | {p['worlds']} "
                         f"| {mean_of(p, 'value').text(scale)}{unit} |")
    return lines


def _noise_section(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    lines = ["", "## Run-to-run noise", "",
             f"One world's pass run {rows[0]['runs']} times (the same world and seeds):", "",
             "| figure | mean | sd | range |", "|---|---|---|---|"]
    lines += [f"| {r['figure']} | {_num(r['mean'])} | {_num(r['sd'])} | {_num(r['range'])} |"
              for r in rows]
    return lines


def _num(value) -> str:
    return "-" if value is None else f"{value:.3g}"


def _verdicts(tables: dict) -> list[str]:
    out = []
    paired = {(p["sides"], p["difference"], p["metric"]): p for p in tables["paired"]}
    for sides in ("lane", "both"):
        p = paired.get((sides, "irm - rm", "success_rate"))
        if p:
            held = p["value_low"] is not None and p["value_low"] > 0
            out.append(f"- irm - rm ({sides}): {mean_of(p, 'value').text(100)} points "
                       f"(the paper, one lane: +32): "
                       + _verdict(p, held, "holds, the interval above zero."))
    p = paired.get(("lane", "rm - basic", "robot_seconds"))
    if p:
        held = p["value_high"] is not None and p["value_high"] < 0
        out.append(f"- rm - basic robot time (lane): {mean_of(p, 'value').text()} s "
                   "(the paper: 413.65 - 596.06 = -182.4 s): "
                   + _verdict(p, held, "rm is faster, the interval below zero."))
    rm = next((r for r in tables["table3"] if (r["system"], r["sides"]) == ("rm", "lane")), None)
    if rm and rm["precision_mean"] is not None:
        out.append(f"- rm's precision (lane): {_pct(rm, 'precision')} % (the paper: 100 %).")
    out += _best_trade_off(tables)
    return out or ["- (no finished runs to judge)"]


def _verdict(paired: dict, held: bool, claim: str) -> str:
    if paired["worlds"] < MIN_WORLDS:
        return f"not judged on {paired['worlds']} worlds (fewer than {MIN_WORLDS})."
    return claim if held else "not shown."


def _best_trade_off(tables: dict) -> list[str]:
    rows = tables["table2"]
    if not rows:
        return []
    precise = [r for r in rows if (r["precision_mean"] or 0) >= PRECISION_BAR]
    pool = precise or rows
    best = max(pool, key=lambda r: (r["success_rate_mean"] or 0, -(r["seconds_mean"] or 0)))
    name = f"{best['configuration']} at the {best['percentile']:g}th percentile"
    lines = [f"- Best trade-off of Table 2 (the highest mean success with mean precision >= "
             f"{PRECISION_BAR:.0%}{'' if precise else ': none reaches it, so of all'}): "
             f"{name}, {_pct(best, 'success_rate')} % success, {_pct(best, 'precision')} % "
             "precision."]
    paper = next((r for r in rows if (r["configuration"], r["percentile"]) == ("5:3:2", 40.0)),
                 None)
    if paper is None:
        return lines
    verdict = f"- 5:3:2 at the 40th percentile (the paper's best): {_pct(paper, 'success_rate')} " \
              f"% success, {_pct(paper, 'precision')} % precision: "
    if paper is best:
        return [*lines, verdict + "again the best trade-off here."]
    configurations = {(c.label, c.percentile): c for c in tables["configurations"]}
    difference = best_against(tables["results"],
                              configurations[(best["configuration"], best["percentile"])],
                              configurations[("5:3:2", 40.0)], tables["rmap"])
    success, precision = difference["success_rate"], difference["precision"]
    return [*lines, verdict + f"not the best here ({name} is: paired on the same worlds, "
            f"{success.text(100)} points of success and {precision.text(100)} of precision"
            f"{_within(success, precision)})."]


def _within(*intervals: Interval) -> str:
    spans_zero = all(i.low is not None and i.high is not None and i.low <= 0 <= i.high
                     for i in intervals)
    return "; both intervals hold zero: no configuration is shown better" if spans_zero else ""


def configurations_for(percentiles, ratios) -> list[Configuration]:
    """Every configuration Tables 1 and 2 hold: whose thresholds a run records."""
    return table1_configurations(percentiles) + table2_configurations(ratios, percentiles)
