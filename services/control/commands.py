"""What the CLI's fleet commands do; cli.py only parses and prints."""

from __future__ import annotations

import logging
import signal
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from pydantic import ValidationError
from rich.console import Console
from rich.logging import RichHandler
from rich.table import Table

from deploy.client import query_status, request_shutdown
from deploy.fleet import Fleet, FleetFileError, default_fleet_path, load_fleet
from deploy.supervisor import FleetStartError, Supervisor, run_fleet
from fabric.action import ActionClient, GoalRejected
from fabric.config import free_endpoint, zenoh_config
from fabric.node import Node, RequestError
from fabric.transport import ZenohTransport
from schemas.mission import FleetStatus, MissionFeedback, MissionGoal, MissionResult
from schemas.world import describe_errors
from services.control.display import TourDisplay, report_table
from services.control.errors import FleetError, InputError
from services.recorder import replay as recording
from services.sim.worldgen import generate_world

RUN_DIR = Path("run")
RECORDINGS_DIR = Path("recordings")


@dataclass(frozen=True)
class Launch:
    fleet_file: Path | None
    endpoint: str | None
    robot: str | None
    world: Path | None
    record: Path | None
    default_seed: int
    gui: bool = False


def load(fleet_file: Path | None, robot: str | None) -> Fleet:
    """The fleet file, with the robot id from the command line if one was given."""
    try:
        fleet = load_fleet(fleet_file or default_fleet_path())
        if robot is None:
            return fleet
        return Fleet.model_validate({**fleet.model_dump(), "robot": robot})
    except FleetFileError as exc:
        raise InputError(str(exc)) from exc
    except ValidationError as exc:
        raise InputError(f"--robot {robot!r}:\n{describe_errors(exc)}") from exc


def supervisor_for(launch: Launch, endpoint: str | None = None) -> tuple[Supervisor, Path]:
    """The supervisor for this launch, and the MCAP file its recorder will write."""
    fleet = load(launch.fleet_file, launch.robot)
    world = str(launch.world or _default_world(launch.default_seed))
    overrides: dict[str, dict] = {name: {"world": world} for name in ("sim", "navigation",
                                                                     "control")}
    if launch.record is not None and launch.record.exists():
        raise InputError(f"{launch.record} exists: a recording is never overwritten; "
                         "remove it or choose another --record")
    record = launch.record or (RECORDINGS_DIR / time.strftime("%Y-%m-%dT%H-%M-%SZ.mcap",
                                                              time.gmtime())).resolve()
    overrides["recorder"] = {"path": str(record)}
    if launch.gui:
        overrides["sim"]["gui"] = True
    supervisor = Supervisor(fleet, overrides=overrides, endpoint=endpoint or launch.endpoint,
                            log_dir=RUN_DIR / "logs")
    return supervisor, record


def _default_world(seed: int) -> Path:
    """The embedded default: the generated world of a fixed seed, written where services read."""
    path = (RUN_DIR / "worlds" / f"orchard-{seed}.json").resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(generate_world(seed).model_dump_json(indent=2))
    return path


def up(launch: Launch, console: Console) -> int:
    supervisor, record = supervisor_for(launch)
    # The supervisor reports starts, restarts and stops through logging: show them.
    logging.basicConfig(level=logging.INFO, format="%(message)s", datefmt="[%X]",
                        handlers=[RichHandler(console=console, show_path=False)])
    console.print(f"starting fleet {supervisor.fleet.robot} on {supervisor.endpoint}, "
                  f"recording to {record}")
    return run_fleet(supervisor)


def down(fleet_file: Path | None, endpoint: str | None, robot: str | None) -> FleetStatus:
    fleet = load(fleet_file, robot)
    try:
        return request_shutdown(endpoint or fleet.router.listen, fleet.robot)
    except RuntimeError as exc:
        raise FleetError(str(exc)) from exc


def status(fleet_file: Path | None, endpoint: str | None, robot: str | None) -> FleetStatus:
    fleet = load(fleet_file, robot)
    try:
        return query_status(endpoint or fleet.router.listen, fleet.robot)
    except RuntimeError as exc:
        raise FleetError(str(exc)) from exc


def status_table(fleet: FleetStatus) -> Table:
    table = Table(title=f"fleet {fleet.robot}")
    for column in ("service", "state", "pid", "restarts"):
        table.add_column(column)
    for s in fleet.services:
        table.add_row(s.name, s.state, str(s.pid or "-"), str(s.restarts))
    return table


def run_tour(fleet_file: Path | None, endpoint: str | None, robot: str | None,
             tree_ids: list[str] | None, console: Console) -> dict:
    fleet = load(fleet_file, robot)
    result = mission(endpoint or fleet.router.listen, fleet.robot, tree_ids, console)
    return tour_report(result)


def demo(launch: Launch, tree_ids: list[str] | None, console: Console) -> dict:
    """up + run + down in one process; picks a free port unless an endpoint is given."""
    supervisor, record = supervisor_for(launch, endpoint=launch.endpoint or free_endpoint())
    map_seconds = ensure_map(console)
    started = time.monotonic()
    try:
        startup = supervisor.start()
        console.print(f"fleet up in {startup:.1f} s")
        result = mission(supervisor.endpoint, supervisor.fleet.robot, tree_ids, console)
    except FleetStartError as exc:
        raise FleetError(str(exc)) from exc
    finally:
        supervisor.stop()
    report = tour_report(result)
    report["map_seconds"] = round(map_seconds, 2)
    report["fleet_startup_seconds"] = round(startup, 2)
    report["fleet_seconds"] = round(time.monotonic() - started, 2)
    report["recording"] = str(record)
    return report


def ensure_map(console: Console) -> float:
    """Load the reachability map, building it first if there is none for this URDF (the cache is
    keyed by the URDF's sha256); returns the seconds it took."""
    from services.harvest.rmap import DEFAULT_MAP_PATH, load_or_build_map

    started = time.monotonic()
    with console.status(f"reachability map {DEFAULT_MAP_PATH.name}: loading, or building "
                        "once for this URDF"):
        load_or_build_map()
    return time.monotonic() - started


def mission(endpoint: str, robot: str, tree_ids: list[str] | None,
            console: Console) -> MissionResult:
    """Send the tour to the mission executor and follow it; Ctrl-C cancels it."""
    transport = ZenohTransport(zenoh_config(connect=[endpoint]))
    node = Node("cli", robot, transport)
    try:
        if not transport.wait_for_router(timeout=5.0):
            raise FleetError(f"no fleet on {endpoint}: start one with `orchard up`")
        client = ActionClient(node, node.keys.mission, MissionGoal, MissionFeedback,
                              MissionResult)
        with TourDisplay(console) as display:
            handle = _send_with_retry(client, MissionGoal(tree_ids=tree_ids), display.update)
            outcome = _follow(handle)
        if outcome.result is None:
            raise FleetError(f"mission {outcome.status.value}: {outcome.reason}")
        console.print(report_table(outcome.result))
        return outcome.result
    finally:
        node.close()
        transport.close()


def _send_with_retry(client: ActionClient, goal: MissionGoal, on_feedback, tries: int = 20):
    """The mission executor may still be joining the fabric: retry only a missing reply."""
    for attempt in range(tries):
        try:
            return client.send_goal(goal, on_feedback, timeout=2.0)
        except GoalRejected as exc:
            if "no reply" not in str(exc) or attempt == tries - 1:
                raise FleetError(f"the mission was not accepted: {exc}") from exc
            time.sleep(0.25)
    raise AssertionError("unreachable")


def _follow(handle):
    interrupted = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: interrupted.set())
    try:
        while not handle.wait(0.2):
            if interrupted.is_set():
                interrupted.clear()
                try:
                    handle.cancel()
                except RequestError as exc:
                    raise FleetError(f"could not cancel the mission: {exc}") from exc
        return handle.result(timeout=5.0)
    finally:
        signal.signal(signal.SIGINT, previous)


def tour_report(result: MissionResult) -> dict:
    return {
        "stops": [s.model_dump(mode="json") for s in result.stops],
        "reached": sum(s.reached for s in result.stops),
        "sim_seconds": result.sim_seconds,
        "wall_seconds": result.wall_seconds,
    }


def summarize_recording(path: Path) -> dict:
    try:
        return recording.summarize(path)
    except ValueError as exc:
        raise InputError(str(exc)) from exc


def summary_table(summary: dict) -> Table:
    table = Table(title=f"{summary['path']}: {summary['message_count']} messages, "
                        f"{summary['duration_s']:.1f} s")
    for column in ("channel", "schema", "messages"):
        table.add_column(column)
    for channel in summary["channels"]:
        table.add_row(channel["topic"], channel["schema"], str(channel["count"]))
    return table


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
