"""The `orchard` command line: worlds, fleet, missions, maps, recordings, calibration, perception.

Exit status: 0 success, 1 the mission ran but not every stop was reached (or the fleet could not
do what was asked), 2 bad input.
"""

from __future__ import annotations

import argparse

from rich.console import Console

from cli import calibrate, experiment, fleet, perception, plan, replay, station, world
from cli import map as reachability_map
from cli.errors import FleetError, InputError
from schemas.world import WorldFileError

COMMAND_GROUPS = (world, fleet, station, reachability_map, plan, replay, calibrate, perception,
                  experiment)


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    console = Console(stderr=True)
    try:
        return args.handler(args, console)
    except (WorldFileError, InputError) as exc:
        console.print(f"[red]orchard {args.command}:[/] {exc}", highlight=False)
        return 2
    except FleetError as exc:
        console.print(f"[red]orchard {args.command}:[/] {exc}", highlight=False)
        return 1


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="orchard", description=__doc__.splitlines()[0])
    subparsers = top.add_subparsers(dest="command", required=True)
    for group in COMMAND_GROUPS:
        group.add_parsers(subparsers)
    return top
