"""`orchard replay FILE`: a recording's channels and counts, or its messages published again.

A replay never actuates a robot. By default it republishes every recorded key under `replay/`
(`orchard/husky1/navigation/cmd_vel` -> `replay/orchard/husky1/navigation/cmd_vel`), on a session of
its own with the fleet's `replay` credentials, which the router lets publish nowhere else.
`--into-live` publishes on the recorded keys themselves, and is refused (exit 2) wherever a
running fleet owns them: on a fleet's router, or where a recorded robot's services are alive.
"""

from __future__ import annotations

import argparse
import signal
import threading
from collections.abc import Callable
from pathlib import Path

from rich.console import Console

from cli.argtypes import positive_float
from cli.display import emit, summary_table
from cli.errors import FleetError, InputError
from cli.fleet import fleet_options
from cli.lifecycle import RUN_DIR, load
from deploy.access import REPLAY_USER, find_credentials
from fabric.credentials import Credentials, CredentialsError
from fabric.session import ConnectError, open_client
from fabric.transport import ZenohTransport
from schemas.keys import REPLAY_PREFIX, Keys, replayed, split
from services.recorder import replay as recording


def add_parsers(subparsers) -> None:
    replay = subparsers.add_parser("replay", parents=[fleet_options()],
                                   help="replay or summarise a recording")
    replay.add_argument("file", type=Path)
    replay.add_argument("--speed", type=positive_float, default=1.0)
    replay.add_argument("--summary", action="store_true", help="print channels and counts only")
    replay.add_argument("--unseen-plot", type=Path, metavar="PNG",
                        help="draw what a tree's stops left unseen and the stations irm looked "
                             "from (with --tree), instead of replaying")
    replay.add_argument("--tree", default="tree1", help="the tree of --unseen-plot")
    replay.add_argument("--into-live", action="store_true",
                        help=f"publish on the recorded keys, not under {REPLAY_PREFIX}/; refused "
                             "where a running fleet owns them")
    replay.set_defaults(handler=_replay)


def _replay(args: argparse.Namespace, console: Console) -> int:
    if args.unseen_plot is not None:
        from services.recorder.unseen_plot import plot_unseen  # matplotlib: only when asked

        try:
            shown = plot_unseen(args.file, args.tree, args.unseen_plot)
        except recording.RecordingError as exc:
            raise InputError(str(exc)) from exc
        emit(args, console, shown, f"wrote {args.unseen_plot}: {shown['unseen_first']} unseen "
             f"voxels after the first views, {shown['unseen_last']} at the end")
        return 0
    if args.summary:
        summary = summarize_recording(args.file)
        if not args.json:
            console.print(summary_table(summary))
        emit(args, console, summary, None)
        return 0
    count = replay_recording(args.file, args.speed, args.fleet, args.endpoint, console,
                             into_live=args.into_live, run_dir=args.run_dir)
    prefix = None if args.into_live else f"{REPLAY_PREFIX}/"
    where = "on the recorded keys" if prefix is None else f"under {prefix}"
    emit(args, console, {"replayed": count, "prefix": prefix},
         f"replayed {count} messages {where}")
    return 0


def summarize_recording(path: Path) -> dict:
    try:
        return recording.summarize(path)
    except ValueError as exc:
        raise InputError(str(exc)) from exc


def replay_recording(path: Path, speed: float, fleet_file: Path | None, endpoint: str | None,
                     console: Console, into_live: bool = False,
                     run_dir: Path = RUN_DIR) -> int:
    summary = summarize_recording(path)  # a bad file is an input error before anything is sent
    fleet = load(fleet_file, None)
    endpoint = endpoint or fleet.router.listen
    try:
        credentials = find_credentials(run_dir, endpoint, REPLAY_USER)
    except CredentialsError as exc:
        raise InputError(str(exc)) from exc
    try:
        transport = open_client([endpoint], credentials)
    except ConnectError as exc:
        raise FleetError(str(exc)) from exc
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        publish: Callable[[str, bytes], None]
        if into_live:
            _refuse_owned_keys(transport, endpoint, credentials, summary)
            publish = transport.publish
            console.print(f"replaying {path} at {speed}x onto its own keys")
        else:
            def publish(key: str, payload: bytes) -> None:
                transport.publish(replayed(key), payload)
            console.print(f"replaying {path} at {speed}x under {REPLAY_PREFIX}/")
        return recording.replay(path, publish, speed=speed, stop=stop)
    finally:
        signal.signal(signal.SIGINT, previous)
        transport.close()


def _refuse_owned_keys(transport: ZenohTransport, endpoint: str,
                       credentials: Credentials | None, summary: dict) -> None:
    """InputError where a running fleet owns keys of the recording: never actuate a robot."""
    if credentials is not None:
        raise InputError(f"--into-live: {endpoint} is a running fleet's router, which owns its "
                         f"robot's keys (and lets replay publish only under {REPLAY_PREFIX}/); "
                         "replay without --into-live, or stop the fleet first")
    alive = [token for keys in _recorded_robots(summary)
             for token in transport.live_tokens(keys.alive_any)]
    if alive:
        raise InputError(f"--into-live: a running fleet owns the recorded keys ({', '.join(alive)}"
                         f" alive on {endpoint}); replay without --into-live, or stop the fleet "
                         "first")


def _recorded_robots(summary: dict) -> list[Keys]:
    robots = set()
    for channel in summary["channels"]:
        parts = split(channel["topic"])
        if parts is not None:
            try:
                robots.add(Keys(parts[0]))
            except ValueError:  # no fleet can run under a name that is not a robot id
                continue
    return sorted(robots, key=lambda keys: keys.robot)
