"""`orchard replay FILE`: a recording's channels and counts, or its messages published again."""

from __future__ import annotations

import argparse
import signal
import threading
from pathlib import Path

from rich.console import Console

from fabric.config import zenoh_config
from fabric.transport import ZenohTransport
from services.control.cli.argtypes import positive_float
from services.control.cli.display import emit, summary_table
from services.control.cli.errors import FleetError, InputError
from services.control.cli.fleet import fleet_options, load
from services.recorder import replay as recording


def add_parsers(subparsers) -> None:
    replay = subparsers.add_parser("replay", parents=[fleet_options()],
                                   help="replay or summarise a recording")
    replay.add_argument("file", type=Path)
    replay.add_argument("--speed", type=positive_float, default=1.0)
    replay.add_argument("--summary", action="store_true", help="print channels and counts only")
    replay.set_defaults(handler=_replay)


def _replay(args: argparse.Namespace, console: Console) -> int:
    if args.summary:
        summary = summarize_recording(args.file)
        if not args.json:
            console.print(summary_table(summary))
        emit(args, console, summary, None)
        return 0
    count = replay_recording(args.file, args.speed, args.fleet, args.endpoint, console)
    emit(args, console, {"replayed": count}, f"replayed {count} messages")
    return 0


def summarize_recording(path: Path) -> dict:
    try:
        return recording.summarize(path)
    except ValueError as exc:
        raise InputError(str(exc)) from exc


def replay_recording(path: Path, speed: float, fleet_file: Path | None, endpoint: str | None,
                     console: Console) -> int:
    summarize_recording(path)  # a bad file is an input error before anything is published
    fleet = load(fleet_file, None)
    endpoint = endpoint or fleet.router.listen
    transport = ZenohTransport(zenoh_config(connect=[endpoint]))
    if not transport.wait_for_router(timeout=5.0):
        transport.close()
        raise FleetError(f"no Zenoh router on {endpoint}: start the fleet or give --endpoint")
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        console.print(f"replaying {path} at {speed}x")
        return recording.replay(path, transport.publish, speed=speed, stop=stop)
    finally:
        signal.signal(signal.SIGINT, previous)
        transport.close()
