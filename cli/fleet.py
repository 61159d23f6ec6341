"""`orchard up|down|status|run|demo`: start, stop and ask the fleet, and run missions on it."""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import ValidationError
from rich.console import Console
from rich.logging import RichHandler

from cli.argtypes import endpoint, new_file, pace, percentile, tls_endpoint, tree_ids, weights
from cli.display import (
    TourDisplay,
    emit,
    paper_table,
    report_table,
    status_table,
)
from cli.errors import FleetError, InputError
from cli.world import DEFAULT_WORLD_SEED, default_world, surveyed_world
from deploy.access import CLI_USER, find_credentials
from deploy.client import query_status, request_shutdown
from deploy.fleet import Fleet, FleetFileError, default_fleet_path, load_fleet
from deploy.supervisor import FleetStartError, Supervisor, run_fleet
from evaluation.fruit_truth import (
    BeforeAfter,
    FruitTruthWatch,
    judge_world,
    load_fruits,
    save_fruits,
)
from fabric.action import ActionClient, GoalRejected
from fabric.config import free_endpoint
from fabric.credentials import Credentials, CredentialsError
from fabric.node import Node, RequestError
from fabric.session import ConnectError, open_client
from schemas.action import GoalStatus
from schemas.failure import FailureCode
from schemas.mission import FleetStatus, MissionFeedback, MissionGoal, MissionResult
from schemas.world import World, describe_errors, load_world
from services.control.journal import read_journal
from services.recorder.config import default_recording_path

RUN_DIR = Path("run")
JOURNAL_FILE = "mission-journal.json"  # the mission executor's (services/control/journal.py)
TRUTH_BEFORE_FILE = "mission-truth-before.json"  # the judge's: the fruits at a mission's start
GUI_REAL_TIME_FACTOR = 1.0  # a window to watch: the world at its own pace
# The simulator gets the launch's world file; the planners (and perception, for its canopy
# record) only its surveyed part (no fruits).
PLANNERS = ("navigation", "harvest", "control", "perception")


@dataclass(frozen=True)
class Launch:
    fleet_file: Path | None
    endpoint: str | None
    robot: str | None
    world: Path | None
    record: Path | None
    default_seed: int
    gui: bool = False
    run_dir: Path = RUN_DIR
    sim_config: dict = field(default_factory=dict)  # SimConfig overrides (the pace, ...)
    harvest_config: dict = field(default_factory=dict)  # HarvestConfig overrides
    lan: tuple[str, ...] = ()  # the router's tls/ endpoints for other hosts
    tls_dir: Path | None = None  # their certificates, where not made at the start


def fleet_options() -> argparse.ArgumentParser:
    """Where the fleet is: the options every command that talks to it shares."""
    fleet = argparse.ArgumentParser(add_help=False)
    fleet.add_argument("--fleet", type=Path, default=None, help="fleet file (deploy/fleet.toml)")
    fleet.add_argument("--endpoint", type=endpoint, default=None,
                       help="the router's Zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    fleet.add_argument("--robot", default=None, help="robot id (default: the fleet file's)")
    fleet.add_argument("--json", action="store_true", help="end stdout with a JSON line")
    fleet.add_argument("--run-dir", type=Path, default=RUN_DIR,
                       help="where `orchard up` keeps its logs and, while the fleet runs, its "
                            "credentials (auth/, 0600), which the other commands read "
                            f"(default: {RUN_DIR}/)")
    return fleet


def add_parsers(subparsers) -> None:
    fleet = fleet_options()
    launch = argparse.ArgumentParser(add_help=False)
    launch.add_argument("--world", type=Path, default=None,
                        help=f"world file (default: generated with seed {DEFAULT_WORLD_SEED})")
    launch.add_argument("--record", type=new_file, default=None,
                        help="MCAP file to record to (default: recordings/<start time>.mcap)")
    launch.add_argument("--gui", action="store_true",
                        help="open the PyBullet window (needs a display); default headless")
    launch.add_argument("--real-time-factor", type=pace, default=None, metavar="X",
                        help="sim seconds per wall second, for a person watching (Foxglove, "
                             "the GUI); default 0: unpaced, as fast as the machine goes while "
                             "something moves (1 with --gui)")
    launch.add_argument("--wind", choices=("none", "light", "moderate"), default=None,
                        help="fruits sway on their stems in seeded gusts (the levels: "
                             "docs/simulation.md; default: the fleet file's, none)")
    launch.add_argument("--servo", choices=("on", "off"), default=None,
                        help="the pick's close look before it reaches in (default on)")
    launch.add_argument("--weights", type=weights, default=None, metavar="HI:RI:MI",
                        help="the index weights rm and irm score fruits by (default: the map's "
                             "CRS, 5:3:2; 0:1:0 is RI alone)")
    launch.add_argument("--percentile", type=percentile, default=None, metavar="P",
                        help="rm and irm attempt fruits whose score reaches the Pth percentile "
                             "of the map's (default 40)")
    launch.add_argument("--decision", choices=("map", "map_and_trees"), default=None,
                        help="map: the map's verdict alone (Tables 1 and 2); map_and_trees: "
                             "also the pick's grasp test among the trees (default)")
    tour = argparse.ArgumentParser(add_help=False)
    what = tour.add_mutually_exclusive_group(required=True)
    what.add_argument("--tour", action="store_true",
                      help="drive to every tree's nominal stop in order and look")
    what.add_argument("--resume", action="store_true",
                      help="go on with the mission a crash of the executor cut short (its "
                           "journal in the run directory), reporting it as one mission")
    what.add_argument("--system", choices=("basic", "rm", "irm"), default=None,
                      help="harvest every tree with the paper's system: basic (all fruits in "
                           "the workspace), rm (the map's pick), irm (rm, then stations by "
                           "inverse reachability)")
    tour.add_argument("--trees", type=tree_ids, default=None,
                      help="comma-separated tree ids (default: all)")
    tour.add_argument("--sides", choices=("lane", "both"), default=None,
                      help="lane: each tree from its nominal stop; both: then again from the "
                           "far lane (default: both for a harvest, lane for a tour)")

    lan = argparse.ArgumentParser(add_help=False)
    lan.add_argument("--listen", type=tls_endpoint, action="append", default=[],
                     metavar="tls/HOST:PORT",
                     help="also listen there for other hosts (a ground station, a remote CLI), "
                          "over mutual TLS; repeatable. Its access bundle, to copy to them, is "
                          "written under the run directory's auth/")
    lan.add_argument("--tls-dir", type=Path, default=None, metavar="DIR",
                     help="the CA and certificates for --listen (ca.pem, router.pem, "
                          "router.key, client.pem, client.key); default: made at every start")
    subparsers.add_parser("up", parents=[fleet, launch, lan],
                          help="start the fleet and supervise it").set_defaults(handler=_up)
    subparsers.add_parser("down", parents=[fleet], help="stop a running fleet"
                          ).set_defaults(handler=_down)
    subparsers.add_parser("status", parents=[fleet], help="list the fleet's services"
                          ).set_defaults(handler=_status)
    subparsers.add_parser("run", parents=[fleet, tour], help="run a mission on a running fleet"
                          ).set_defaults(handler=_run)
    subparsers.add_parser("demo", parents=[fleet, launch, tour], help="up + run + down, headless"
                          ).set_defaults(handler=_demo)
    subparsers.add_parser("cancel", parents=[fleet],
                          help="cancel the running mission, wherever it was started"
                          ).set_defaults(handler=_cancel)


# --- handlers
def _up(args: argparse.Namespace, console: Console) -> int:
    supervisor, record = supervisor_for(_launch(args))
    # The supervisor reports starts, restarts and stops through logging: show them.
    logging.basicConfig(level=logging.INFO, format="%(message)s", datefmt="[%X]",
                        handlers=[RichHandler(console=console, show_path=False)])
    console.print(f"starting fleet {supervisor.fleet.robot} on {supervisor.endpoint}, "
                  f"recording to {record}")
    return run_fleet(supervisor)


def _down(args: argparse.Namespace, console: Console) -> int:
    fleet = load(args.fleet, args.robot)
    endpoint = args.endpoint or fleet.router.listen
    credentials = cli_credentials(args.run_dir, endpoint)
    try:
        status = request_shutdown(endpoint, fleet.robot, credentials=credentials)
    except RuntimeError as exc:
        raise FleetError(_with_hint(str(exc), credentials, args.run_dir, endpoint)) from exc
    emit(args, console, status.model_dump(mode="json"), "fleet stopped")
    return 0


def _status(args: argparse.Namespace, console: Console) -> int:
    status = fleet_status(args.fleet, args.endpoint, args.robot, args.run_dir)
    if not args.json:
        console.print(status_table(status))
    emit(args, console, status.model_dump(mode="json"), None)
    return 0


def _run(args: argparse.Namespace, console: Console) -> int:
    fleet = load(args.fleet, args.robot)
    endpoint = args.endpoint or fleet.router.listen
    credentials = cli_credentials(args.run_dir, endpoint)
    try:
        result, canceled, truth = mission(endpoint, fleet.robot, _goal(args), console,
                                          credentials, args.run_dir)
    except FleetError as exc:
        hint = _with_hint(str(exc), credentials, args.run_dir, endpoint)
        raise FleetError(hint + _resume_hint(args.run_dir)) from exc
    return _finish(args, console, tour_report(result, canceled, truth))


def _resume_hint(run_dir: Path) -> str:
    """What is left of a mission whose executor went away, and how to go on with it."""
    try:
        journal = read_journal(run_dir / JOURNAL_FILE)
    except ValueError:
        return ""
    if journal is None or journal.finished:
        return ""
    done = ", ".join(journal.done) or "none yet"
    return (f"\nthe mission's journal has the parts of the tour done ({done}); "
            "`orchard run --resume` goes on from there")


def _cancel(args: argparse.Namespace, console: Console) -> int:
    fleet = load(args.fleet, args.robot)
    endpoint = args.endpoint or fleet.router.listen
    credentials = cli_credentials(args.run_dir, endpoint)
    try:
        goal_id = cancel_mission(endpoint, fleet.robot, credentials)
    except FleetError as exc:
        raise FleetError(_with_hint(str(exc), credentials, args.run_dir, endpoint)) from exc
    emit(args, console, {"canceled": goal_id}, f"mission {goal_id} canceled")
    return 0


def _demo(args: argparse.Namespace, console: Console) -> int:
    started = time.monotonic()
    report = demo(_launch(args), _goal(args), console)
    report["total_wall_seconds"] = round(time.monotonic() - started, 2)
    return _finish(args, console, report)


def _launch(args: argparse.Namespace) -> Launch:
    world = args.world.resolve() if args.world else None
    if world is not None:
        load_world(world)  # reject a bad world before anything starts
    # the fleet file's (or SimConfig's unpaced default) pace, unless one is asked for
    factor = args.real_time_factor
    if factor is None and args.gui:
        factor = GUI_REAL_TIME_FACTOR
    sim: dict = {} if factor is None else {"real_time_factor": factor}
    if args.wind is not None:
        sim["wind"] = args.wind
    harvest: dict = {} if args.servo is None else {"servo": {"enabled": args.servo == "on"}}
    for name in ("weights", "percentile", "decision"):
        if getattr(args, name) is not None:
            harvest[name] = getattr(args, name)
    return Launch(fleet_file=args.fleet, endpoint=args.endpoint, robot=args.robot, world=world,
                  record=args.record.resolve() if args.record else None,
                  default_seed=DEFAULT_WORLD_SEED, gui=args.gui, run_dir=args.run_dir,
                  sim_config=sim, harvest_config=harvest,
                  lan=tuple(getattr(args, "listen", ())), tls_dir=getattr(args, "tls_dir", None))


def _goal(args: argparse.Namespace) -> MissionGoal:
    """The tour, or a harvest with the system asked; `--trees` (argtypes.tree_ids: at least one
    id) or None for every tree; or the journal's mission, resumed."""
    if getattr(args, "resume", False):
        return MissionGoal(resume=True)
    if args.system is None:
        return MissionGoal(tree_ids=args.trees, sides=args.sides or "lane")
    return MissionGoal(kind="harvest", system=args.system, tree_ids=args.trees,
                       sides=args.sides or "both")


def _finish(args: argparse.Namespace, console: Console, report: dict) -> int:
    closing = f"{report['reached']}/{len(report['stops'])} stops reached"
    if "harvested" in report:
        if not args.json:
            console.print(paper_table(report))
        closing += (f"; {report['harvested']}/{report['fruits']} fruits harvested "
                    f"({report['success_rate']:.1%}), {report['failed_attempts']} failed "
                    "attempts")
    failed = report.get("stops_failed", [])
    if failed:
        closing += "; harvest not performed at " + ", ".join(
            f"stop {f['stop']} ({f['tree_id']}: {f['code'] or f['reason']})" for f in failed)
    if report["canceled"]:
        closing += " before the mission was canceled"
    if "recording" in report:
        closing += (f"; fleet up in {report['fleet_startup_seconds']:.1f} s, "
                    f"{report['total_wall_seconds']:.1f} s in all; recording {report['recording']}"
                    f" (orchard replay {report['recording']} --summary)")
    emit(args, console, report, closing)
    # a station the base could not get to is a fruit skipped, as in the paper; a tree's own
    # stop missed is a mission that did not do its work
    done = not report["canceled"] and not failed and all(
        stop["reached"] for stop in report["stops"] if not stop.get("station"))
    return 0 if done else 1


# --- what they do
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
    world = launch.world or default_world(launch.default_seed, launch.run_dir / "worlds")
    surveyed = str(surveyed_world(Path(world), launch.run_dir / "worlds"))
    overrides: dict[str, dict] = {name: {"world": surveyed} for name in PLANNERS}
    overrides["sim"] = {"world": str(world)}
    if launch.record is not None and launch.record.exists():
        raise InputError(f"{launch.record} exists: a recording is never overwritten; "
                         "remove it or choose another --record")
    record = launch.record or default_recording_path().resolve()
    overrides["recorder"] = {"path": str(record)}
    overrides["control"]["journal_path"] = str(launch.run_dir.resolve() / JOURNAL_FILE)
    # the simulator's restart state lives with the fleet's other run files
    overrides["sim"]["state_file"] = str(launch.run_dir.resolve() / f"sim-state-{fleet.robot}.json")
    if launch.gui:
        overrides["sim"]["gui"] = True
    overrides["sim"].update(launch.sim_config)
    overrides["harvest"].update(launch.harvest_config)
    supervisor = Supervisor(fleet, overrides=overrides, endpoint=endpoint or launch.endpoint,
                            run_dir=launch.run_dir, lan=launch.lan, tls_dir=launch.tls_dir)
    return supervisor, record


def fleet_status(fleet_file: Path | None, endpoint: str | None, robot: str | None,
                 run_dir: Path = RUN_DIR) -> FleetStatus:
    fleet = load(fleet_file, robot)
    endpoint = endpoint or fleet.router.listen
    credentials = cli_credentials(run_dir, endpoint)
    try:
        return query_status(endpoint, fleet.robot, credentials=credentials)
    except RuntimeError as exc:
        raise FleetError(_with_hint(str(exc), credentials, run_dir, endpoint)) from exc


def cli_credentials(run_dir: Path, endpoint: str) -> Credentials | None:
    """The CLI's credentials for the fleet on `endpoint` that `orchard up` started with this
    run directory; None where there is none (the router will then refuse the connection)."""
    try:
        return find_credentials(run_dir, endpoint, CLI_USER)
    except CredentialsError as exc:
        raise InputError(str(exc)) from exc


def _with_hint(message: str, credentials: Credentials | None, run_dir: Path,
               endpoint: str) -> str:
    if credentials is not None:
        return message
    return (f"{message}\n(no fleet credentials for {endpoint} under {run_dir}/auth: "
            "run this where `orchard up` runs, or give its --run-dir)")


def demo(launch: Launch, goal: MissionGoal, console: Console) -> dict:
    """up + run + down in one process; picks a free port unless an endpoint is given."""
    supervisor, record = supervisor_for(launch, endpoint=launch.endpoint or free_endpoint())
    map_seconds = ensure_map(console)
    world = judge_world(launch.world, launch.default_seed)
    started = time.monotonic()
    oracle = None
    try:
        startup = supervisor.start()
        console.print(f"fleet up in {startup:.1f} s")
        if goal.kind == "harvest":  # the judge's own grasp checks, while the robot works
            from evaluation.harvest_report import grasp_oracle_in_background

            oracle = grasp_oracle_in_background(world)
        result, canceled, truth = mission(supervisor.endpoint, supervisor.fleet.robot, goal,
                                          console, supervisor.credentials(CLI_USER),
                                          launch.run_dir)
        recordings = supervisor.status().recordings
    except FleetStartError as exc:
        raise FleetError(str(exc)) from exc
    finally:
        supervisor.stop()
    report = tour_report(result, canceled, truth, world, oracle)
    report["recordings"] = recordings  # more than one where the recorder restarted
    report["map_seconds"] = round(map_seconds, 2)
    report["fleet_startup_seconds"] = round(startup, 2)
    report["fleet_seconds"] = round(time.monotonic() - started, 2)
    report["recording"] = str(record)
    return report


def ensure_map(console: Console) -> float:
    """Make sure the reachability map fits this URDF and map code (the cache is keyed by their
    sha256), building it first where it does not; returns the seconds it took."""
    # Only its meta is read to check it; Pinocchio and the map code load for a build alone.
    from services.harvest.reach.map_file import DEFAULT_MAP_PATH, stored_map_fits

    started = time.monotonic()
    if not stored_map_fits(DEFAULT_MAP_PATH):
        from services.harvest.reach.cache import load_or_build_map

        with console.status(f"reachability map {DEFAULT_MAP_PATH.name}: building it once for "
                            "this URDF"):
            load_or_build_map()
    return time.monotonic() - started


@contextmanager
def cli_node(endpoint: str, robot: str, credentials: Credentials | None) -> Iterator[Node]:
    """A session of the CLI's own on the fleet's router, closed on leaving."""
    try:
        transport = open_client([endpoint], credentials)
    except ConnectError as exc:
        raise FleetError(str(exc)) from exc
    node = Node("cli", robot, transport)
    try:
        if not transport.wait_for_router(timeout=5.0):
            raise FleetError(f"no fleet on {endpoint}: start one with `orchard up`")
        yield node
    finally:
        node.close()
        transport.close()


def mission(endpoint: str, robot: str, goal: MissionGoal, console: Console,
            credentials: Credentials | None = None, run_dir: Path | None = None
            ) -> tuple[MissionResult, bool, BeforeAfter | None]:
    """Send the mission to the executor and follow it; Ctrl-C or SIGTERM cancels it. Returns
    the result, whether it was canceled (its result then ends early), and for a harvest the
    fruits' truth before and after it (the simulator's evaluation channel, the judge's; None if
    none came). The truth before is kept in `run_dir`, so a resumed mission is judged from its
    start."""
    with cli_node(endpoint, robot, credentials) as node:
        # the truth before: the first message the watch hears, within a second of sim time
        # (1 Hz), long before the mission's first grasp (it drives and looks first): the
        # mission need not wait for it
        truth = FruitTruthWatch(node)
        client = ActionClient(node, node.keys.mission, MissionGoal, MissionFeedback,
                              MissionResult)
        with TourDisplay(console) as display:
            handle = _send_with_retry(client, goal, display.update)
            before = _truth_before(truth, goal, run_dir)
            outcome = _follow(handle)
        if outcome.result is None:
            raise FleetError(f"mission {outcome.status.value}: {outcome.reason}")
        console.print(report_table(outcome.result))
        harvest = outcome.result.kind == "harvest"
        after = truth.after(time.monotonic()) if before and harvest else None
        judged = (before, after) if before and after else None
        return outcome.result, outcome.status is GoalStatus.CANCELED, judged


def _truth_before(truth: FruitTruthWatch, goal: MissionGoal, run_dir: Path | None):
    """The fruits' truth at the mission's start: now, or for a resumed mission the one kept
    when it began."""
    path = None if run_dir is None else Path(run_dir) / TRUTH_BEFORE_FILE
    if goal.resume and path is not None and path.exists():
        return load_fruits(path)
    before = truth.first()
    if path is not None and before is not None:
        save_fruits(path, before)
    return before


def cancel_mission(endpoint: str, robot: str, credentials: Credentials | None) -> str:
    """Cancel the mission the fleet is running, whoever started it; returns its goal id."""
    with cli_node(endpoint, robot, credentials) as node:
        client = ActionClient(node, node.keys.mission, MissionGoal, MissionFeedback,
                              MissionResult)
        try:
            response = client.cancel_active()
        except RequestError as exc:
            raise FleetError(f"the mission executor did not answer: {exc}") from exc
    if not response.accepted:
        raise FleetError(f"nothing to cancel: {response.reason}")
    return response.goal_id


def _send_with_retry(client: ActionClient, goal: MissionGoal, on_feedback, tries: int = 20):
    """The mission executor may still be joining the fabric: retry only a missing reply."""
    for attempt in range(tries):
        try:
            return client.send_goal(goal, on_feedback, timeout=2.0)
        except GoalRejected as exc:
            if exc.code is not FailureCode.NO_REPLY or attempt == tries - 1:
                raise FleetError(f"the mission was not accepted: {exc}") from exc
            time.sleep(0.25)
    raise AssertionError("unreachable")


def _follow(handle):
    interrupted = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: interrupted.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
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
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def tour_report(result: MissionResult, canceled: bool = False,
                truth: BeforeAfter | None = None, world: World | None = None,
                oracle: Callable[[str], set[str]] | None = None) -> dict:
    """`oracle`: `world`'s grasp oracle where it is being worked out already."""
    report = {
        "kind": result.kind, "system": result.system,
        "stops": [s.model_dump(mode="json") for s in result.stops],
        "reached": sum(s.reached for s in result.stops),
        # a reached stop whose harvest a fault left undone: the run did not do its work
        "stops_failed": [{"stop": i + 1, "tree_id": s.tree_id, "side": s.side,
                          "station": s.station, "reason": s.reason,
                          "code": None if s.code is None else s.code.value}
                         for i, s in enumerate(result.stops) if s.harvest_failed],
        "canceled": canceled,
        "sim_seconds": result.sim_seconds,
        "wall_seconds": result.wall_seconds,
    }
    if result.kind == "harvest" and truth is not None:
        # the pick's IK loads only for a harvest's report
        from evaluation.harvest_report import grasp_oracle, harvest_report

        if oracle is None and world is not None:
            oracle = grasp_oracle(world)
        judged = harvest_report(result, *truth, oracle)
        report |= {k: v for k, v in judged.items() if k != "sim_seconds"}
        report["mission_seconds"] = judged["sim_seconds"]
    return report
