"""The fleet supervisor: the fleet's Zenoh router and the parent of every service process.

`orchard up` runs one. It generates the fleet's credentials and access control (deploy/access.py),
opens the router session (which refuses any connection without them), starts the services in
fleet order (the first, the recorder, alone, then the others together, each awaited until it
declares its liveliness token; each gets its own credentials through `ORCHARD_CREDENTIALS`),
restarts crashed ones by their policy with backoff, answers status and shutdown queries (the
CLI's user only), and stops the others together and then the recorder, so it hears them all and
finishes its MCAP; the credentials go with the router.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import zenoh

from deploy.access import FleetAuth, auth_dir, service_user
from deploy.fleet import Fleet, ServiceSpec
from deploy.logs import open_log, rotate_log
from deploy.policy import RestartHistory
from deploy.tls import TlsSetupError
from fabric.credentials import ENV_VAR as CREDENTIALS_ENV_VAR
from fabric.credentials import Credentials
from fabric.node import Node
from fabric.transport import Closeable, ZenohTransport
from schemas.base import Header, Time
from schemas.keys import Keys, split
from schemas.mission import FleetRequest, FleetStatus, RecordingStarted, ServiceState

log = logging.getLogger(__name__)

PROJECT_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_RUN_DIR = Path("run")
POLL_S = 0.1
SOURCE = "supervisor"

State = Literal["starting", "alive", "restarting", "stopped", "failed"]


class FleetStartError(RuntimeError):
    """The fleet could not start: names the service and where its log is."""


class FleetStopping(FleetStartError):
    """A service was to be started while the fleet is being stopped."""


@dataclass
class _Child:
    name: str
    spec: ServiceSpec
    config: dict[str, Any]
    history: RestartHistory
    state: State = "stopped"
    process: subprocess.Popen | None = None
    restarts: int = 0
    alive: bool = False
    # False until start() has seen it announce: a service that cannot start once fails the start
    supervised: bool = False
    started_at: float = 0.0
    announced: threading.Event = field(default_factory=threading.Event)


class Supervisor:
    def __init__(self, fleet: Fleet, overrides: dict[str, dict] | None = None,
                 endpoint: str | None = None, log_dir: Path | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 run_dir: Path | None = None, lan: Sequence[str] = (),
                 tls_dir: Path | None = None) -> None:
        """`run_dir` holds the fleet's credentials while it runs (`auth/`, where the CLI finds
        them) and, unless `log_dir` says otherwise, the services' logs (`logs/`). `lan`: the
        router's `tls/` endpoints for other hosts, with the certificates in `tls_dir` or ones
        made at each start (deploy/tls.py)."""
        overrides = overrides or {}
        unknown = sorted(set(overrides) - set(fleet.services))
        if unknown:
            raise ValueError(f"configuration overrides for services not in the fleet: {unknown}")
        self.fleet = fleet
        self.endpoint = endpoint or fleet.router.listen
        self.lan, self.tls_dir = list(lan), tls_dir
        self.run_dir = Path(run_dir) if run_dir is not None else DEFAULT_RUN_DIR
        self.log_dir = Path(log_dir) if log_dir is not None else self.run_dir / "logs"
        self.keys = Keys(fleet.robot)
        self._clock = clock
        self._children = [_Child(name, spec, {**spec.config, **overrides.get(name, {})},
                                 RestartHistory(spec, clock))
                          for name, spec in fleet.enabled_services().items()]
        self._by_name = {child.name: child for child in self._children}
        self.auth = FleetAuth(fleet.robot, [child.name for child in self._children])
        self._lock = threading.Lock()  # guards the children's fields and the recordings
        self._recordings: list[str] = []
        self._spawn_lock = threading.Lock()  # no child may be spawned once stopping has begun
        self._stopping = False
        self._stopped = threading.Event()
        self._shutdown = threading.Event()
        self._force = threading.Event()
        self._monitor_stop = threading.Event()
        self._monitor: threading.Thread | None = None
        self._transport: ZenohTransport | None = None
        self._declared: list[Closeable] = []
        self._node: Node | None = None

    # lifecycle

    def start(self) -> float:
        """Open the router, start the first service, then the others together, and wait for each
        to be alive; returns the seconds it took."""
        if self._monitor is not None or self._stopping:
            raise RuntimeError("a supervisor starts only once")
        began = time.monotonic()
        self._open_router()
        self._monitor = threading.Thread(target=self._monitor_loop, name="fleet-monitor",
                                         daemon=True)
        self._monitor.start()
        try:
            # the first (the recorder) is up before anything else speaks; the others start
            # together, which their imports and map loads on two cores make faster than in turn
            first, *rest = self._children
            self._spawn(first)
            self._await_alive(first)
            for child in rest:
                self._spawn(child)
            for child in rest:
                self._await_alive(child)
        except BaseException:
            self.stop()
            raise
        elapsed = time.monotonic() - began
        log.info("fleet of %d services up in %.2f s", len(self._children), elapsed)
        return elapsed

    def stop(self) -> None:
        """Stop the services (the first last), then close the router. Safe to call again."""
        self._shutdown.set()
        self._stop_children()
        self._close_router()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until a shutdown is requested (query, signal, `interrupt`); False on timeout."""
        return self._shutdown.wait(timeout)

    def interrupt(self) -> None:
        """First call asks for a clean stop; a second one stops waiting for services to exit."""
        if self._shutdown.is_set():
            self._force.set()
        self._shutdown.set()

    def __enter__(self) -> Supervisor:
        self.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.stop()

    def status(self) -> FleetStatus:
        with self._lock:
            services = [ServiceState(name=c.name, state=c.state, restarts=c.restarts,
                                     pid=c.process.pid if c.process else None, alive=c.alive)
                        for c in self._children]
        header = self._node.header(self.keys.fleet_status) if self._node else \
            Header(stamp=Time.now(), source=SOURCE, sequence=0)
        with self._lock:
            recordings = list(self._recordings)
        return FleetStatus(header=header, robot=self.fleet.robot, services=services,
                           recordings=recordings)

    def log_path(self, name: str) -> Path:
        return self.log_dir / f"{name}.log"

    def credentials(self, user: str) -> Credentials:
        """This start's credentials of `user` (deploy.access: CLI_USER, REPLAY_USER,
        service_user(name)), for a client in this process."""
        return self.auth.credentials(user)

    # the router and its queryables

    def _open_router(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        where = ", ".join([self.endpoint, *self.lan])
        try:
            self._transport = self.auth.open_router(self.run_dir, self.endpoint, self.lan,
                                                    self.tls_dir)
        except TlsSetupError as exc:
            raise FleetStartError(str(exc)) from exc
        except zenoh.ZError as exc:
            raise FleetStartError(f"cannot open the fleet's router on {where} "
                                  f"(is another fleet running there?): {exc}") from exc
        self._node = node = Node(SOURCE, self.fleet.robot, self._transport)
        self._declared = [self._transport.watch_liveliness(self.keys.alive_any,
                                                           self._on_liveliness)]
        node.subscribe(self.keys.recording, RecordingStarted, self._on_recording)
        node.serve(self.keys.fleet_status, FleetRequest, self._on_status_query)
        # the shutdown reply must leave before the router closes, or `orchard down` would hear
        # nothing: stop only once it is sent
        node.serve(self.keys.fleet_shutdown, FleetRequest, self._on_shutdown_query,
                   after_reply=self._shutdown.set)
        log.info("fleet router listening on %s for robot %s", where, self.fleet.robot)
        for remote in self.lan:
            log.info("%s: mutual TLS; a remote CLI or ground station copies %s", remote,
                     auth_dir(self.run_dir, remote))

    def _on_recording(self, message: RecordingStarted) -> None:
        with self._lock:
            if message.path not in self._recordings:
                self._recordings.append(message.path)
        log.info("recording to %s", message.path)

    def _close_router(self) -> None:
        with self._spawn_lock:
            transport, self._transport = self._transport, None
            declared, self._declared = self._declared, []
            node, self._node = self._node, None
        if transport is None:
            return
        if node is not None:
            node.close()
        for item in reversed(declared):
            try:
                item.close()
            except Exception:
                log.debug("undeclare failed", exc_info=True)
        transport.close()
        self.auth.remove()

    def _on_liveliness(self, key: str, alive: bool) -> None:
        parts = split(key)
        child = self._by_name.get(parts[1]) if parts else None
        if child is None:
            return
        with self._lock:
            child.alive = alive
            if alive and child.state == "starting":
                child.state = "alive"
                child.announced.set()

    def _on_status_query(self, _: FleetRequest) -> FleetStatus:
        return self.status()

    def _on_shutdown_query(self, _: FleetRequest) -> FleetStatus:
        log.info("shutdown requested over Zenoh")
        self._stop_children()
        return self.status()

    # starting and restarting

    def _await_alive(self, child: _Child) -> None:
        """Wait for a child spawned for the first time to announce itself."""
        assert child.process is not None
        deadline = time.monotonic() + child.spec.start_timeout_s
        while not child.announced.wait(POLL_S):
            if self._shutdown.is_set() or self._stopping:
                raise FleetStopping(f"start interrupted while waiting for {child.name}")
            code = child.process.poll()
            if code is not None:
                raise FleetStartError(f"{child.name} exited with code {code} before it was "
                                      f"alive; see {self.log_path(child.name)}")
            if time.monotonic() > deadline:
                raise FleetStartError(f"{child.name} was not alive within "
                                      f"{child.spec.start_timeout_s:g} s; "
                                      f"see {self.log_path(child.name)}")
        with self._lock:
            child.supervised = True
        log.info("%s alive (pid %d)", child.name, child.process.pid)

    def _spawn(self, child: _Child) -> None:
        command = [sys.executable, "-m", child.spec.module, "--robot", self.fleet.robot,
                   "--connect", self.endpoint, "--config-json", json.dumps(child.config)]
        first = child.process is None and child.restarts == 0
        credentials = self.auth.path(service_user(child.name))
        with self._spawn_lock:
            if self._stopping:
                raise FleetStopping(f"not starting {child.name}: the fleet is stopping")
            with self._lock:
                child.state, child.alive = "starting", False
                child.announced.clear()
            with open_log(self.log_path(child.name), fresh=first) as log_file:
                log_file.write(f"--- supervisor {time.strftime('%Y-%m-%d %H:%M:%S')}: "
                               f"{shlex.join(command)}\n")
                log_file.flush()
                try:
                    process = subprocess.Popen(command, stdin=subprocess.DEVNULL,
                                               stdout=log_file, stderr=subprocess.STDOUT,
                                               env=_child_env(credentials),
                                               start_new_session=True)
                except OSError as exc:
                    with self._lock:
                        child.state = "failed"
                    raise FleetStartError(f"cannot start {child.name}: {exc}") from exc
            with self._lock:
                child.process, child.started_at = process, self._clock()
        log.info("started %s (pid %d)", child.name, process.pid)

    def _monitor_loop(self) -> None:
        while not self._monitor_stop.wait(POLL_S):
            for child in self._children:
                try:
                    self._check(child)
                    rotate_log(self.log_path(child.name))  # deploy/logs.py: copy, truncate
                except FleetStopping:
                    return
                except Exception:  # the monitor must outlive any one service's trouble
                    log.exception("supervising %s failed", child.name)

    def _check(self, child: _Child) -> None:
        now = self._clock()
        with self._lock:
            if not child.supervised:
                return
            state, process = child.state, child.process
        if state in ("starting", "alive") and process is not None:
            code = process.poll()
            if code is not None:
                self._on_exit(child, code)
            elif state == "starting" and now - child.started_at > child.spec.start_timeout_s:
                log.error("%s was not alive within %g s of its restart: killing it",
                          child.name, child.spec.start_timeout_s)
                _signal_group(process, signal.SIGKILL)
        elif state == "restarting" and child.history.due():
            with self._lock:
                child.restarts += 1
            self._spawn(child)

    def _on_exit(self, child: _Child, code: int) -> None:
        with self._lock:
            verdict = child.history.on_exit(code)
            child.state, child.process, child.alive = verdict.state, None, False
        if verdict.state == "restarting":
            log.warning("%s exited with code %d: restarting in %.2f s", child.name, code,
                        verdict.delay_s)
        elif verdict.state == "failed":
            log.error("%s exited with code %d and is failed (restart=%s, %d restarts); see %s",
                      child.name, code, child.spec.restart, child.restarts,
                      self.log_path(child.name))
        else:
            log.info("%s exited cleanly", child.name)

    # stopping

    def _stop_children(self) -> None:
        with self._spawn_lock:
            first, self._stopping = not self._stopping, True
        if not first:
            self._stopped.wait()
            return
        self._monitor_stop.set()
        if self._monitor is not None and self._monitor is not threading.current_thread():
            self._monitor.join()
        # as they started: the others together, then the first (the recorder hears them all)
        first_child, *rest = self._children
        for group in (rest, [first_child]):
            stopping = [(child, self._ask_to_stop(child)) for child in reversed(group)]
            for child, process in stopping:
                self._await_stop(child, process)
        self._stopped.set()
        log.info("fleet stopped")

    def _ask_to_stop(self, child: _Child) -> subprocess.Popen | None:
        """SIGTERM to a running child; its process, or None if none runs."""
        with self._lock:
            process, child.supervised = child.process, False
        if process is None or process.poll() is not None:
            return None
        log.info("stopping %s (pid %d)", child.name, process.pid)
        _signal_group(process, signal.SIGTERM)
        return process

    def _await_stop(self, child: _Child, process: subprocess.Popen | None) -> None:
        """Wait for a child asked to stop, killing it after its stop timeout."""
        if process is not None:
            deadline = time.monotonic() + child.spec.stop_timeout_s
            while process.poll() is None and time.monotonic() < deadline:
                if self._force.wait(0.02):
                    break
            if process.poll() is None:
                log.warning("%s did not stop within %g s: killing it", child.name,
                            child.spec.stop_timeout_s)
                _signal_group(process, signal.SIGKILL)
                process.wait()
        with self._lock:
            child.process, child.alive = None, False
            if child.state != "failed":
                child.state = "stopped"


def _signal_group(process: subprocess.Popen, signum: int) -> None:
    """Signal the service and anything it started: each child leads its own process group."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signum)


def _child_env(credentials: Path) -> dict[str, str]:
    env = dict(os.environ)
    # `python -m` must find the project's packages whatever the supervisor's working directory
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(PROJECT_ROOT), env.get("PYTHONPATH"))
                                        if p)
    env["PYTHONUNBUFFERED"] = "1"  # a crash's last lines reach its log
    # a path, not the password: neither `ps` nor the service's log shows the secret
    env[CREDENTIALS_ENV_VAR] = str(credentials.resolve())
    return env


# helpers for the CLI


def run_fleet(supervisor: Supervisor) -> int:
    """`orchard up`: start the fleet, run until SIGINT/SIGTERM or a shutdown query, stop it."""

    def on_signal(signum: int, _frame: object) -> None:
        log.info("signal %d: stopping the fleet", signum)
        supervisor.interrupt()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        supervisor.start()
        supervisor.wait()
    except FleetStartError as exc:
        log.error("%s", exc)
        return 1
    finally:
        supervisor.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0
