"""`orchard plan bases`: where the base should stand to harvest a set of fruits.

The handler raises InputError (exit status 2) for bad input. The planner (and Pinocchio) loads
only when the command runs.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from rich.console import Console

from cli.argtypes import output_file
from cli.errors import InputError
from schemas.world import WORLD_FORMAT, WorldFileError, load_world


def add_parsers(subparsers) -> None:
    """Register `plan` and its `bases` subcommand on the `orchard` subparsers."""
    parser = subparsers.add_parser("plan", help="plan offline")
    sub = parser.add_subparsers(dest="plan_command", required=True)
    bases = sub.add_parser("bases", help="base poses (stations) that harvest the given fruits")
    bases.add_argument("--fruits", type=Path, required=True,
                       help='JSON: [{"id": ..., "position": [x, y, z]}, ...] (world frame) or a '
                            "world file (its fruits)")
    bases.add_argument("--world", type=Path, required=True, help="world file")
    bases.add_argument("--map", type=Path, default=None,
                       help="reachability map (default maps/indy7_husky.npz, built if absent)")
    bases.add_argument("--method", choices=("cover", "paper"), default="cover")
    bases.add_argument("--json", action="store_true", help="end stdout with a JSON line")
    bases.add_argument("--plot", type=output_file, default=None, help="draw the plan to this PNG")
    bases.set_defaults(handler=_bases)


def read_fruits(path: Path):
    """FruitTargets from a list of {id, position[, tree_id]} or a world file; InputError else."""
    from services.harvest.placement.fruits_and_stations import FruitTarget

    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not JSON ({exc})") from None
    if isinstance(data, dict) and data.get("format") == WORLD_FORMAT:
        data = data.get("fruits", [])
    if not isinstance(data, list):
        raise InputError(f"{path}: expected a list of fruits, got a JSON {type(data).__name__}")
    fruits, seen = [], set()
    for i, item in enumerate(data):
        where = f"{path}: fruit {i}"
        if not isinstance(item, dict) or not isinstance(item.get("id"), str) or not item["id"]:
            raise InputError(f"{where}: needs a non-empty string 'id'")
        position = item.get("position")
        if (not isinstance(position, list) or len(position) != 3
                or not all(_is_finite_number(v) for v in position)):
            raise InputError(f"{where} ({item['id']}): 'position' must be three finite numbers")
        if item["id"] in seen:
            raise InputError(f"{where}: duplicate id {item['id']!r}")
        seen.add(item["id"])
        tree = item.get("tree_id")
        fruits.append(FruitTarget(item["id"], tuple(float(v) for v in position),
                                  tree if isinstance(tree, str) else None))
    return fruits


def _is_finite_number(value) -> bool:
    """JSON numbers only: true and false are ints to Python but no coordinates."""
    return isinstance(value, int | float) and not isinstance(value, bool) \
        and math.isfinite(value)


def _maps(map_path: Path | None, console: Console):
    from services.harvest.placement.planner import PlanningMaps
    from services.harvest.reach.map_file import MapFileError, load_map

    try:
        if map_path is None:
            with console.status("loading (or building) the reachability map"):
                return PlanningMaps.load()
        return PlanningMaps.from_map(load_map(map_path), map_path)
    except MapFileError as exc:
        raise InputError(str(exc)) from None


def _bases(args: argparse.Namespace, console: Console) -> int:
    from services.harvest.placement.planner import plan_bases

    try:
        world = load_world(args.world)
    except WorldFileError as exc:
        raise InputError(str(exc)) from None
    fruits = read_fruits(args.fruits)
    maps = _maps(args.map, console)
    plan = plan_bases(fruits, world, maps, maps.config.model_copy(update={"method": args.method}))
    if args.plot is not None:
        from services.harvest.placement.plot import draw_plan

        console.print(f"wrote {draw_plan(plan, world, fruits, args.plot)}")
    if args.json:
        print(json.dumps(plan.to_json()))
        return 0
    for station in plan.stations:
        base = station.base
        console.print(f"base ({base[0]:.2f}, {base[1]:.2f}, yaw {math.degrees(base[2]):.0f} deg):"
                      f" {', '.join(station.fruit_ids)}  (CRS {station.score:.2f})")
    for item in plan.unreachable:
        console.print(f"[yellow]{item['id']}[/]: {item['reason']}")
    console.print(f"{len(plan.stations)} stations, drive {plan.drive_length_m:.1f} m, "
                  f"{plan.timing_ms['total']:.1f} ms ({args.method})")
    return 0
