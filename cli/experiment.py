"""`orchard experiment run|report|plot`: the paper's Tables 1-3 over many orchards, fanned out
over this machine's cores or a Ray cluster (evaluation/experiment/)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console

from cli.argtypes import percentile, positive_int, seeds, tree_ids, weights
from cli.errors import FleetError, InputError

TABLES = {1, 2, 3}


def tables(text: str) -> set[int]:
    try:
        chosen = {int(t) for t in text.split(",") if t.strip()}
    except ValueError:
        chosen = set()
    if not chosen or not chosen <= TABLES:
        raise argparse.ArgumentTypeError(f"{text!r}: tables are 1, 2 and 3, comma-separated")
    return chosen


def _list_of(kind, what: str):
    def parse(text: str) -> list:
        values = [kind(t) for t in text.split(",") if t.strip()]
        if not values:
            raise argparse.ArgumentTypeError(f"no {what} given")
        return list(dict.fromkeys(values))
    return parse


def add_parsers(subparsers) -> None:
    experiment = subparsers.add_parser("experiment", help="the paper's Tables 1-3 over many "
                                       "orchards (reads the truth: for evaluation)")
    sub = experiment.add_subparsers(dest="experiment_command", required=True)
    grid = argparse.ArgumentParser(add_help=False)
    grid.add_argument("--weights", type=_list_of(weights, "weights"), default=None,
                      metavar="HI:RI:MI,...", help="Table 2's ratios (default 5:3:2, 6:3:1, "
                      "4:3:3, 3:5:2)")
    grid.add_argument("--percentiles", type=_list_of(percentile, "percentiles"), default=None,
                      metavar="P,...", help="the thresholds of Tables 1 and 2 (default 20, 30, "
                      "40, 50, 60)")
    grid.add_argument("--json", action="store_true", help="end stdout with a JSON line")
    run = sub.add_parser("run", parents=[grid], help="run what the tables need (finished runs "
                         "in DIR are kept), then write the report")
    run.add_argument("--tables", type=tables, default={1, 2, 3}, help="e.g. 1,2,3 (default)")
    run.add_argument("--seeds", type=seeds, required=True, help="world seeds: 1-6, 1,4,9")
    run.add_argument("--out", type=Path, required=True, help="the experiment's directory")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, default=1,
                       help="fleets at once on this machine (default 1)")
    where.add_argument("--ray", metavar="ADDRESS", default=None,
                       help="run each mission as a task on this Ray cluster (`local`: start "
                            "one here); needs the cluster extra")
    run.add_argument("--trees", type=tree_ids, default=None,
                     help="only these trees (shorter missions; default all)")
    run.add_argument("--keep-recordings", action="store_true",
                     help="keep each run's MCAP under DIR/work/ (about 30 MB a mission)")
    run.set_defaults(handler=_run)
    for name, handler, text in (("report", _report, "rebuild the CSVs, report.md and the "
                                 "plots from DIR/runs"), ("plot", _plot, "redraw the plots")):
        command = sub.add_parser(name, parents=[grid], help=text)
        command.add_argument("dir", type=Path)
        command.set_defaults(handler=handler)


def _run(args: argparse.Namespace, console: Console) -> int:
    from cli.lifecycle import ensure_map
    from evaluation.experiment.plan import code_version, plan_runs
    from evaluation.experiment.report import configurations_for
    from evaluation.experiment.sweep import local_pool, run_sweep

    percentiles, ratios = _grid(args)
    ensure_map(console)  # built once, before any fleet: every run reads it
    rmap = _map()
    extra = {"map": {"code_sha256": rmap.meta.get("code_sha256"),
                     "thresholds": _thresholds(configurations_for(percentiles, ratios), rmap)}}
    specs = plan_runs(args.tables, args.seeds, tuple(args.trees) if args.trees else None,
                      percentiles=percentiles, ratios=ratios)
    code = code_version()
    runner = local_pool(args.workers) if args.ray is None else _ray(args.ray)
    console.print(f"{len(specs)} runs for tables {sorted(args.tables)} on seeds "
                  f"{args.seeds[0]}..{args.seeds[-1]}, "
                  + (f"{args.workers} at once here" if args.ray is None else f"on Ray {args.ray}")
                  + f"; code {code[:21]}")
    args.out.mkdir(parents=True, exist_ok=True)
    outcome = run_sweep(specs, args.out, code, runner, console, args.keep_recordings, extra)
    summary = {"runs": len(specs), "done": outcome.done, "kept": outcome.kept,
               "missing": outcome.missing, "interrupted": outcome.interrupted,
               "wall_seconds": round(outcome.wall_seconds, 1)}
    if outcome.interrupted:
        console.print(f"stopped: {outcome.done} runs finished in this sweep; `orchard "
                      f"experiment run` again with the same --out goes on with the rest")
        _emit(args, summary)
        return 1
    _build(args.out, percentiles, ratios, rmap, outcome.wall_seconds, console)
    console.print(f"{outcome.done} runs done, {outcome.kept} kept from before, "
                  f"{len(outcome.missing)} missing, in {outcome.wall_seconds / 60:.1f} min; "
                  f"report {args.out / 'report.md'}")
    _emit(args, summary)
    return 1 if outcome.missing else 0


def _report(args: argparse.Namespace, console: Console) -> int:
    from evaluation.experiment.report import CSV_TABLES

    percentiles, ratios = _grid(args)
    # the runs' recorded thresholds first; the map only for a configuration they lack
    tables = _build(args.dir, percentiles, ratios, _map(), None, console)
    console.print(f"report {args.dir / 'report.md'}")
    _emit(args, {"tables": {k: tables[k] for k in CSV_TABLES}})
    return 0


def _plot(args: argparse.Namespace, console: Console) -> int:
    from evaluation.experiment.plots import write_plots

    percentiles, ratios = _grid(args)
    tables = _tables(args.dir, percentiles, ratios, _map())
    written = write_plots(args.dir / "plots", tables)
    console.print("\n".join(str(p) for p in written))
    _emit(args, {"plots": [str(p) for p in written]})
    return 0


def _build(out: Path, percentiles, ratios, rmap, wall_seconds, console: Console) -> dict:
    from evaluation.experiment.report import build_report
    from evaluation.tuning_worlds import not_held_out_note

    if not (out / "runs").is_dir():
        raise InputError(f"{out}: no runs/ here (write one with `orchard experiment run`)")
    try:
        tables = build_report(out, percentiles, ratios, rmap, wall_seconds)
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    console.print(not_held_out_note(tables["results"].seeds) or "no seed here was used for "
                  "tuning: the figures are held out")
    return tables


def _tables(out: Path, percentiles, ratios, rmap) -> dict:
    from evaluation.experiment.report import tables_of

    try:
        return tables_of(out, percentiles, ratios, rmap)
    except (OSError, ValueError) as exc:
        raise InputError(str(exc)) from exc


def _grid(args: argparse.Namespace) -> tuple:
    from evaluation.experiment.plan import PERCENTILES, TABLE2_RATIOS

    return (tuple(args.percentiles or PERCENTILES),
            tuple(tuple(w) for w in args.weights) if args.weights else TABLE2_RATIOS)


def _map():
    from services.harvest.reach.cache import load_or_build_map

    return load_or_build_map()


def _thresholds(configurations, rmap) -> dict:
    from evaluation.experiment.classify import thresholds

    return thresholds(configurations, rmap)


def _ray(address: str):
    from evaluation.experiment.cluster import ClusterUnavailable, ray_runner

    try:
        import ray  # noqa: F401
    except ImportError as exc:
        from evaluation.experiment.cluster import INSTALL_HINT

        raise InputError(f"--ray: {INSTALL_HINT}") from exc
    factory = ray_runner(address)

    def runner(*args):
        try:
            return factory(*args)
        except ClusterUnavailable as exc:
            raise FleetError(str(exc)) from exc
    return runner


def _emit(args: argparse.Namespace, payload: dict) -> None:
    if args.json:
        print(json.dumps(payload))
