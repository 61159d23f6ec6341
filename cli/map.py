"""`orchard map build|query|show|verify`: the reachability map from the command line.

Every handler raises InputError (exit status 2) for bad input; argparse itself rejects malformed
arguments with status 2. The map code (and Pinocchio) loads only when a map command runs.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from cli.argtypes import (
    existing_file,
    output_file,
    percentile,
    positive_float,
    positive_int,
    seed,
)
from cli.errors import InputError

INDEX_CHOICES = ("ri", "mi", "hi", "crs", "manipulability")


def _weights(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not three numbers HI,RI,MI") from None
    if len(values) != 3 or min(values) < 0 or sum(values) <= 0:
        raise argparse.ArgumentTypeError(f"need three non-negative numbers HI,RI,MI, got {text}")
    return values  # type: ignore[return-value]


def add_parsers(subparsers) -> None:
    """Register `map` and its four subcommands on the `orchard` subparsers."""
    from services.harvest.reach.map_file import DEFAULT_MAP_PATH

    parser = subparsers.add_parser("map", help="build, query, draw and verify the reachability map")
    sub = parser.add_subparsers(dest="map_command", required=True)
    as_json = argparse.ArgumentParser(add_help=False)
    as_json.add_argument("--json", action="store_true", help="end stdout with a JSON line")
    map_file = argparse.ArgumentParser(add_help=False)
    map_file.add_argument("--map", type=existing_file, default=None,
                          help=f"map file (default {DEFAULT_MAP_PATH.name} in maps/)")

    build = sub.add_parser("build", parents=[as_json], help="build the map and write it")
    build.add_argument("--resolution", type=positive_float, default=0.08, help="voxel edge (m)")
    build.add_argument("--orientations", type=positive_int, default=50)
    build.add_argument("--roll", choices=("free", "fixed"), default="free")
    build.add_argument("--weights", type=_weights, default=(5.0, 3.0, 2.0), help="HI,RI,MI")
    build.add_argument("--seed", type=seed, default=0)
    build.add_argument("--format", choices=("npz", "json"), default="npz")
    build.add_argument("--out", type=output_file, default=None,
                       help="output file (default maps/indy7_husky.npz or .json)")
    build.set_defaults(handler=_build)

    query = sub.add_parser("query", parents=[as_json, map_file], help="score points")
    query.add_argument("--points", type=existing_file, required=True,
                       help="JSON: [[x, y, z], ...] or {\"points\": [...]}, link0 frame (m)")
    query.add_argument("--percentile", type=percentile, default=40.0,
                       help="harvestable if CRS is at least this percentile (default 40)")
    query.set_defaults(handler=_query)

    show = sub.add_parser("show", parents=[map_file], help="draw the map (Figure 11) to a PNG")
    show.add_argument("--out", type=output_file, default=Path("rm.png"))
    show.add_argument("--index", choices=INDEX_CHOICES, default="crs")
    show.set_defaults(handler=_show)

    verify = sub.add_parser("verify", parents=[as_json, map_file],
                            help="precision and recall against a many-restart oracle")
    verify.add_argument("--samples", type=positive_int, default=2000)
    verify.add_argument("--restarts", type=positive_int, default=256)
    verify.add_argument("--seed", type=seed, default=0)
    verify.set_defaults(handler=_verify)


def _load(args: argparse.Namespace):
    from services.harvest.reach.map_file import DEFAULT_MAP_PATH, MapFileError, load_map

    try:
        return load_map(args.map or DEFAULT_MAP_PATH)
    except MapFileError as exc:
        raise InputError(str(exc)) from None


def _build(args: argparse.Namespace, console: Console) -> int:
    from services.harvest.reach.build import build_map
    from services.harvest.reach.config import MapConfig
    from services.harvest.reach.map_file import DEFAULT_MAP_PATH

    config = MapConfig(resolution=args.resolution, orientations=args.orientations,
                       roll=args.roll, weights=args.weights, seed=args.seed)
    out = args.out or DEFAULT_MAP_PATH.with_suffix(f".{args.format}")
    with Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(),
                  console=console, transient=True) as bar:
        task = bar.add_task("building map", total=1.0)
        rmap = build_map(config, progress=lambda stage, fraction: bar.update(
            task, completed=fraction, description=stage))
    written = rmap.save_json(out) if args.format == "json" else rmap.save(out)
    summary = {**rmap.summary(), "path": str(written)}
    if args.json:
        print(json.dumps(summary))
    else:
        console.print(f"wrote {written}: {summary['voxels']} voxels, {summary['poses']} poses, "
                      f"{summary['reachable_poses']} reachable ({summary['seconds']:.1f} s)")
    return 0


def _read_points(path: Path) -> np.ndarray:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not JSON ({exc})") from None
    points = data.get("points") if isinstance(data, dict) else data
    try:
        array = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        array = np.empty((0, 0))
    if array.ndim != 2 or array.shape[1] != 3 or not np.all(np.isfinite(array)):
        raise InputError(f"{path}: expected a list of [x, y, z] points")
    return array


def _query(args: argparse.Namespace, console: Console) -> int:
    rmap = _load(args)
    points = _read_points(args.points)
    scores = rmap.query(points)
    harvestable = rmap.harvestable(points, args.percentile)
    rows = [{"point": [float(x) for x in point],
             **{name: round(float(scores[name][i]), 6)
                for name in ("ri", "mi", "hi", "crs", "percentile")},
             "harvestable": bool(harvestable[i])} for i, point in enumerate(points)]
    if args.json:
        print(json.dumps({"percentile_threshold": args.percentile,
                          "crs_threshold": rmap.threshold(args.percentile), "points": rows}))
    else:
        for row in rows:
            console.print(f"{row['point']}: CRS {row['crs']:.3f} (percentile "
                          f"{row['percentile']:.0f}), RI {row['ri']:.2f}, MI {row['mi']:.2f}, "
                          f"HI {row['hi']:.2f}{'  harvestable' if row['harvestable'] else ''}")
    return 0


def _show(args: argparse.Namespace, console: Console) -> int:
    from services.harvest.reach.plot import draw_map

    written = draw_map(_load(args), args.out, args.index)
    console.print(f"wrote {written}")
    return 0


def _verify(args: argparse.Namespace, console: Console) -> int:
    from services.harvest.reach.verify import verify_map

    rmap = _load(args)
    with console.status(f"re-solving {args.samples} poses with up to {args.restarts} restarts"):
        report = verify_map(rmap, args.samples, args.seed, args.restarts)
    if args.json:
        print(json.dumps(report))
    else:
        console.print(f"precision {report['precision']:.4f}, recall {report['recall']:.4f} "
                      f"({report['map_reachable']} map / {report['oracle_reachable']} oracle "
                      f"reachable of {report['samples']}, {report['seconds']} s)")
    return 0
