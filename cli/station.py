"""`orchard station`: a ground station on another host, for a fleet that listens over TLS.

On the fleet's host: `orchard up --listen tls/HOST:PORT` writes the access bundle to
`run/auth/tls_HOST_PORT/`. Copy that directory, modes kept, into this host's `run/auth/`
(`scp -rp`), then `orchard station --connect tls/HOST:PORT` and, beside it,
`orchard status|run|cancel --endpoint tcp/127.0.0.1:7448`.
"""

from __future__ import annotations

import argparse
import signal
import threading
from pathlib import Path

from rich.console import Console

from cli.argtypes import endpoint, tls_endpoint
from cli.errors import FleetError
from cli.lifecycle import RUN_DIR, load
from deploy.station import GroundStation, StationError

DEFAULT_LISTEN = "tcp/127.0.0.1:7448"
CONNECT_TIMEOUT_S = 10.0


def add_parsers(subparsers) -> None:
    station = subparsers.add_parser(
        "station", help="a ground station: a router on this host that reaches a fleet's "
                        "router over mutual TLS, for this host's CLIs")
    station.add_argument("--connect", type=tls_endpoint, required=True, metavar="tls/HOST:PORT",
                         help="the fleet router's TLS listener (orchard up --listen)")
    station.add_argument("--listen", type=endpoint, default=DEFAULT_LISTEN,
                         help=f"where this host's CLIs connect (default {DEFAULT_LISTEN})")
    station.add_argument("--run-dir", type=Path, default=RUN_DIR,
                         help="holds the fleet's access bundle (auth/<endpoint>/) and, while the "
                              "station runs, the credentials of its own CLIs "
                              f"(default: {RUN_DIR}/)")
    station.add_argument("--fleet", type=Path, default=None,
                         help="fleet file, for the robot id (deploy/fleet.toml)")
    station.add_argument("--robot", default=None, help="robot id (default: the fleet file's)")
    station.set_defaults(handler=_station)


def _station(args: argparse.Namespace, console: Console) -> int:
    robot = load(args.fleet, args.robot).robot
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with GroundStation(args.connect, args.listen, args.run_dir, robot) as station:
            try:
                seconds = station.open(CONNECT_TIMEOUT_S)
            except StationError as exc:
                raise FleetError(str(exc)) from exc
            console.print(f"ground station on {args.listen}, through to the fleet on "
                          f"{args.connect} in {seconds:.1f} s; here: orchard status "
                          f"--endpoint {args.listen} --run-dir {args.run_dir}")
            stop.wait()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    console.print("ground station stopped")
    return 0
