"""`orchard world generate|check|visibility`, and the embedded default world of the fleet
commands."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rich.console import Console

from cli.argtypes import output_file, seed
from schemas.world import load_world
from services.sim.worldgen import generate_world

DEFAULT_WORLD_SEED = 11


def add_parsers(subparsers) -> None:
    world = subparsers.add_parser("world", help="generate and check world files")
    sub = world.add_subparsers(dest="world_command", required=True)
    generate = sub.add_parser("generate", help="write a generated orchard")
    generate.add_argument("--seed", type=seed, required=True)
    generate.add_argument("--out", type=output_file, required=True)
    generate.set_defaults(handler=_generate)
    check = sub.add_parser("check", help="validate a world file")
    check.add_argument("file", type=Path)
    check.set_defaults(handler=_check)
    ceiling = sub.add_parser("visibility", help="the share of a world's fruits some camera view "
                             "from some reachable base pose shows (reads the truth: for "
                             "evaluation); a few minutes a world")
    which = ceiling.add_mutually_exclusive_group(required=True)
    which.add_argument("--world", type=Path, help="world file")
    which.add_argument("--seed", type=seed, help="a generated world's seed")
    ceiling.add_argument("--json", action="store_true", help="end stdout with a JSON line")
    ceiling.set_defaults(handler=_visibility)


def default_world(seed: int, directory: Path) -> Path:
    """The generated world of `seed`, written into `directory` where the services read it."""
    path = (directory / f"orchard-{seed}.json").resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(generate_world(seed).model_dump_json(indent=2))
    return path


def surveyed_world(world: Path, directory: Path) -> Path:
    """The world as the fleet's planners may know it: the surveyed static orchard (trees,
    posts, obstacles) without its fruits, which only the simulator and the judge see."""
    full = load_world(world)
    path = (directory / f"{world.stem}-surveyed.json").resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(full.model_copy(update={"fruits": []}).model_dump_json(indent=2))
    return path


def _generate(args: argparse.Namespace, console: Console) -> int:
    world = generate_world(args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(world.model_dump_json(indent=2))
    console.print(f"wrote {args.out}: {len(world.trees)} trees, {len(world.fruits)} fruits")
    return 0


def _check(args: argparse.Namespace, console: Console) -> int:
    world = load_world(args.file)
    console.print(f"{args.file}: valid ({len(world.trees)} trees, {len(world.fruits)} fruits, "
                  f"{len(world.obstacles)} obstacles)")
    return 0


def _visibility(args: argparse.Namespace, console: Console) -> int:
    from evaluation.visibility import visibility_ceiling  # the simulator: only when asked

    world = load_world(args.world) if args.world else generate_world(args.seed)
    ceiling = visibility_ceiling(world)
    console.print(f"{world.name}: {ceiling.visible}/{ceiling.fruits} fruits "
                  f"({100 * ceiling.share:.1f} %) show in some view ({ceiling.views} views from "
                  f"{ceiling.bases} base poses); of those {ceiling.reachable} have a grasp from "
                  "some clear base pose")
    for tree, (visible, reachable, fruits) in ceiling.per_tree.items():
        console.print(f"  {tree}: {visible} visible, {reachable} reachable, of {fruits}")
    if args.json:
        print(json.dumps({"world": world.name, **ceiling.as_dict()}))
    return 0
