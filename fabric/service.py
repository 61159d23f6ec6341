"""How every service process starts and stops: arguments, logging, session, token, signals."""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Protocol, TypeVar

from pydantic import BaseModel, ValidationError

from fabric.credentials import ENV_VAR, CredentialsError, credentials_from_environment
from fabric.node import Node
from fabric.session import ConnectError, open_client
from schemas.world import WorldFileError, describe_errors

C = TypeVar("C", bound=BaseModel)
log = logging.getLogger(__name__)
# A thread woken by a message (a command, a query) waits for the one holding the interpreter lock
# at most this long: Python's default 5 ms is a lap of the sim loop's lockstep many times over
SWITCH_INTERVAL_S = 0.0005
LOWEST_PRIORITY = 19  # nice


class Service(Protocol):
    """A service built from its node and configuration (declaring all it serves), then run."""

    def run(self) -> None:
        """Announce once ready to serve, and serve until `node.shutdown` is set."""


def service_arguments(name: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=f"python -m services.{name}")
    parser.add_argument("--robot", default="husky1", help="robot id: the key namespace")
    # A service is a client of the fleet's router: it listens on no port of its own, so nothing
    # reaches it except through the router's access control.
    parser.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                        help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447; the "
                             f"credentials are in the file ${ENV_VAR} names")
    parser.add_argument("--config-json", default="{}", help="service configuration as JSON")
    parser.add_argument("--log-level", default="INFO")
    return parser


def run_service(name: str, config_model: type[C], service: Callable[[Node, C], Service],
                argv: list[str] | None = None, preload: Sequence[str] = ()) -> int:
    """Parse arguments, open the session, build `service(node, config)` and run it until a
    signal stops it. Building is inside the session's try: a constructor that refuses the world
    file exits with status 2, and the session still closes. The `preload` modules are imported
    in the background once the service is built: what it needs only later does not delay its
    start."""
    args = service_arguments(name).parse_args(argv)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    logging.basicConfig(level=args.log_level.upper(),
                        format=f"%(asctime)s {name} %(levelname)s %(name)s: %(message)s")
    try:
        config = config_model.model_validate(json.loads(args.config_json))
    except (ValidationError, json.JSONDecodeError) as exc:
        detail = describe_errors(exc) if isinstance(exc, ValidationError) else str(exc)
        print(f"{name}: invalid configuration\n{detail}", file=sys.stderr)
        return 2
    log.info("configuration: %s", config.model_dump_json())
    try:
        credentials = credentials_from_environment()
    except CredentialsError as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        return 2
    try:
        transport = open_client(args.connect, credentials)
    except ConnectError as exc:
        log.error("%s: %s", exc, exc.__cause__)  # Zenoh's own words, for whoever reads the log
        return 1
    node = Node(name, args.robot, transport)
    _stop_on_signals(node)
    _stop_when_orphaned(node)
    try:
        built = service(node, config)
        if preload:
            import_in_background(preload)
        built.run()
    except WorldFileError as exc:  # every service that reads the world says so the same way
        log.error("%s", exc)
        return 2
    finally:
        node.close()
        transport.close()
    return 0


def lowest_priority_for_this_thread() -> None:
    """Run the calling thread at the lowest CPU priority (Linux gives each thread its own): it
    then takes only time the others leave idle."""
    os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), LOWEST_PRIORITY)


def import_in_background(modules: Sequence[str]) -> threading.Thread:
    """Import `modules` on a daemon thread at the lowest CPU priority, so that it takes only
    time the fleet leaves idle. A module the service imports meanwhile waits on Python's import
    lock for this thread; one that fails to import here fails again, with its error, where the
    service imports it."""

    def load() -> None:
        lowest_priority_for_this_thread()
        began = time.monotonic()
        for module in modules:
            try:
                importlib.import_module(module)
            except ImportError as exc:
                log.warning("preloading %s: %s", module, exc)
        log.info("preloaded %d modules in %.1f s", len(modules), time.monotonic() - began)

    thread = threading.Thread(target=load, name="preload", daemon=True)
    thread.start()
    return thread


def _stop_when_orphaned(node: Node, period_s: float = 0.5) -> None:
    """A service whose supervisor died (even by SIGKILL) stops too, rather than run unsupervised
    and hold the fabric's keys."""
    parent = os.getppid()

    def watch() -> None:
        while not node.shutdown.wait(period_s):
            if os.getppid() != parent:
                log.warning("parent process %d is gone: shutting down", parent)
                node.shutdown.set()

    threading.Thread(target=watch, name="orphan-watch", daemon=True).start()


def _stop_on_signals(node: Node) -> None:
    def handler(signum: int, _frame: object) -> None:
        if node.shutdown.is_set():  # a second signal: the user means it
            sys.exit(128 + signum)
        log.info("signal %d: shutting down", signum)
        node.shutdown.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
