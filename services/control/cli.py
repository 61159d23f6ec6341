"""The `orchard` command line: worlds, the fleet, missions and recordings.

Exit status: 0 success, 1 the mission ran but not every stop was reached, 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

from rich.console import Console

from schemas.world import WorldFileError, load_world
from services.control.argtypes import positive_float
from services.control.errors import FleetError, InputError
from services.harvest.map_cli import add_map_parser
from services.harvest.plan_cli import add_plan_parser

DEFAULT_WORLD_SEED = 11


class UsageError(Exception):
    """Bad arguments or input files: exit status 2 with the message."""


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    console = Console(stderr=True)
    try:
        return args.handler(args, console)
    except (UsageError, WorldFileError, InputError) as exc:
        console.print(f"[red]orchard {args.command}:[/] {exc}", highlight=False)
        return 2
    except FleetError as exc:
        console.print(f"[red]orchard {args.command}:[/] {exc}", highlight=False)
        return 1


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="orchard", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    world = sub.add_parser("world", help="generate and check world files")
    world_sub = world.add_subparsers(dest="world_command", required=True)
    gen = world_sub.add_parser("generate", help="write a generated orchard")
    gen.add_argument("--seed", type=int, required=True)
    gen.add_argument("--out", type=Path, required=True)
    gen.set_defaults(handler=_world_generate)
    check = world_sub.add_parser("check", help="validate a world file")
    check.add_argument("file", type=Path)
    check.set_defaults(handler=_world_check)

    fleet = argparse.ArgumentParser(add_help=False)
    fleet.add_argument("--fleet", type=Path, default=None, help="fleet file (deploy/fleet.toml)")
    fleet.add_argument("--endpoint", default=None, help="the router's Zenoh endpoint")
    fleet.add_argument("--robot", default=None, help="robot id (default: the fleet file's)")
    fleet.add_argument("--json", action="store_true", help="end stdout with a JSON line")

    launch = argparse.ArgumentParser(add_help=False)
    launch.add_argument("--world", type=Path, default=None,
                        help=f"world file (default: generated with seed {DEFAULT_WORLD_SEED})")
    launch.add_argument("--record", type=Path, default=None,
                        help="MCAP file to record to (default: recordings/<start time>.mcap)")
    launch.add_argument("--gui", action="store_true",
                        help="open the PyBullet window (needs a display); default headless")

    tour = argparse.ArgumentParser(add_help=False)
    tour.add_argument("--tour", action="store_true", required=True,
                      help="drive to every tree's nominal stop in order")
    tour.add_argument("--trees", default=None, help="comma-separated tree ids (default: all)")

    sub.add_parser("up", parents=[fleet, launch], help="start the fleet and supervise it"
                   ).set_defaults(handler=_up)
    sub.add_parser("down", parents=[fleet], help="stop a running fleet").set_defaults(handler=_down)
    sub.add_parser("status", parents=[fleet], help="list the fleet's services"
                   ).set_defaults(handler=_status)
    sub.add_parser("run", parents=[fleet, tour], help="run a mission on a running fleet"
                   ).set_defaults(handler=_run)
    sub.add_parser("demo", parents=[fleet, launch, tour], help="up + run + down, headless"
                   ).set_defaults(handler=_demo)

    add_map_parser(sub)
    add_plan_parser(sub)

    replay = sub.add_parser("replay", parents=[fleet], help="replay or summarise a recording")
    replay.add_argument("file", type=Path)
    replay.add_argument("--speed", type=positive_float, default=1.0)
    replay.add_argument("--summary", action="store_true", help="print channels and counts only")
    replay.set_defaults(handler=_replay)
    return parser


def _commands():
    """The fleet commands pull in Zenoh and the supervisor: `world` and `--help` need neither."""
    from services.control import commands

    return commands


def _world_generate(args: argparse.Namespace, console: Console) -> int:
    from services.sim.worldgen import generate_world

    world = generate_world(args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(world.model_dump_json(indent=2))
    console.print(f"wrote {args.out}: {len(world.trees)} trees, {len(world.fruits)} fruits")
    return 0


def _world_check(args: argparse.Namespace, console: Console) -> int:
    world = load_world(args.file)
    console.print(f"{args.file}: valid ({len(world.trees)} trees, {len(world.fruits)} fruits, "
                  f"{len(world.obstacles)} obstacles)")
    return 0


def _launch_options(args: argparse.Namespace):
    world = args.world.resolve() if args.world else None
    if world is not None:
        load_world(world)  # reject a bad world before anything starts
    return _commands().Launch(fleet_file=args.fleet, endpoint=args.endpoint, robot=args.robot,
                           world=world, record=args.record.resolve() if args.record else None,
                           default_seed=DEFAULT_WORLD_SEED, gui=args.gui)


def _up(args: argparse.Namespace, console: Console) -> int:
    return _commands().up(_launch_options(args), console)


def _down(args: argparse.Namespace, console: Console) -> int:
    status = _commands().down(args.fleet, args.endpoint, args.robot)
    _emit(args, console, status.model_dump(mode="json"), "fleet stopped")
    return 0


def _status(args: argparse.Namespace, console: Console) -> int:
    status = _commands().status(args.fleet, args.endpoint, args.robot)
    if not args.json:
        console.print(_commands().status_table(status))
    _emit(args, console, status.model_dump(mode="json"), None)
    return 0


def _run(args: argparse.Namespace, console: Console) -> int:
    report = _commands().run_tour(args.fleet, args.endpoint, args.robot, _trees(args), console)
    return _finish(args, console, report)


def _demo(args: argparse.Namespace, console: Console) -> int:
    started = time.monotonic()
    report = _commands().demo(_launch_options(args), _trees(args), console)
    report["total_wall_seconds"] = round(time.monotonic() - started, 2)
    return _finish(args, console, report)


def _replay(args: argparse.Namespace, console: Console) -> int:
    if args.summary:
        summary = _commands().summarize_recording(args.file)
        if not args.json:
            console.print(_commands().summary_table(summary))
        _emit(args, console, summary, None)
        return 0
    count = _commands().replay_recording(args.file, args.speed, args.fleet, args.endpoint, console)
    _emit(args, console, {"replayed": count}, f"replayed {count} messages")
    return 0


def _trees(args: argparse.Namespace) -> list[str] | None:
    return [t.strip() for t in args.trees.split(",") if t.strip()] if args.trees else None


def _finish(args: argparse.Namespace, console: Console, report: dict) -> int:
    closing = f"{report['reached']}/{len(report['stops'])} stops reached"
    if "recording" in report:
        closing += (f"; fleet up in {report['fleet_startup_seconds']:.1f} s, "
                    f"{report['total_wall_seconds']:.1f} s in all; recording {report['recording']}"
                    f" (orchard replay {report['recording']} --summary)")
    _emit(args, console, report, closing)
    return 0 if all(stop["reached"] for stop in report["stops"]) else 1


def _emit(args: argparse.Namespace, console: Console, payload: dict,
          message: str | None, out: Callable[[str], object] = print) -> None:
    if args.json:
        out(json.dumps(payload))
    elif message:
        console.print(message)


if __name__ == "__main__":
    sys.exit(main())
