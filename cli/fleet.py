"""`orchard up|down|status|run|demo|cancel`: the commands that start, stop and ask the fleet and
run missions on it. The fleet's start and stop are cli/lifecycle.py's, the mission client
cli/mission_client.py's, the judge (in simulation only) cli/judge.py's."""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from rich.console import Console
from rich.logging import RichHandler

from cli.argtypes import endpoint, new_file, pace, percentile, tls_endpoint, tree_ids, weights
from cli.display import emit, judged_table, paper_table, status_table
from cli.errors import FleetError
from cli.lifecycle import (
    GUI_REAL_TIME_FACTOR,
    RUN_DIR,
    Launch,
    cli_credentials,
    ensure_map,
    fleet_status,
    load,
    supervisor_for,
    with_hint,
)
from cli.mission_client import cancel_mission, mission, resume_hint, tour_report
from cli.world import DEFAULT_WORLD_SEED
from deploy.access import CLI_USER
from deploy.client import request_shutdown
from deploy.supervisor import FleetStartError, run_fleet
from fabric.config import free_endpoint
from schemas.mission import MissionGoal
from schemas.world import load_world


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
    run = subparsers.add_parser("run", parents=[fleet, tour],
                                help="run a mission on a running fleet")
    run.add_argument("--judge", action="store_true",
                     help="in simulation: also judge the harvest by the simulator's truth (its "
                          "evaluation channel; a robot in an orchard has none)")
    run.set_defaults(handler=_run)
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
        raise FleetError(with_hint(str(exc), credentials, args.run_dir, endpoint)) from exc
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
    watch = None
    if args.judge:
        from cli.judge import judging

        watch = judging(args.run_dir)
    try:
        result, canceled, truth = mission(endpoint, fleet.robot, _goal(args), console,
                                          credentials, watch)
    except FleetError as exc:
        hint = with_hint(str(exc), credentials, args.run_dir, endpoint)
        raise FleetError(hint + resume_hint(args.run_dir)) from exc
    report = tour_report(result, canceled)
    if args.judge:
        from cli.judge import judged_report

        if truth is None and result.kind == "harvest":
            console.print("[yellow]no truth on the simulator's evaluation channel: the "
                          "robot's own report[/]")
        report = judged_report(report, result, truth)
    return _finish(args, console, report)


def _cancel(args: argparse.Namespace, console: Console) -> int:
    fleet = load(args.fleet, args.robot)
    endpoint = args.endpoint or fleet.router.listen
    credentials = cli_credentials(args.run_dir, endpoint)
    try:
        goal_id = cancel_mission(endpoint, fleet.robot, credentials)
    except FleetError as exc:
        raise FleetError(with_hint(str(exc), credentials, args.run_dir, endpoint)) from exc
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
            console.print(judged_table(report))
        closing += (f"; {report['harvested']}/{report['fruits']} fruits harvested "
                    f"({report['success_rate']:.1%}), {report['failed_attempts']} failed "
                    "attempts")
    elif "believed_harvested" in report:  # no judge: what the robot itself believes
        closing += (f"; {report['believed_harvested']} fruits harvested of "
                    f"{report['believed_attempts']} attempted, as the robot believes")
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


def demo(launch: Launch, goal: MissionGoal, console: Console) -> dict:
    """up + run + down in one process, judged (it starts the simulator); picks a free port
    unless an endpoint is given."""
    from cli.judge import judged_report, judging
    from evaluation.fruit_truth import judge_world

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
                                          judging(launch.run_dir))
        recordings = supervisor.status().recordings
    except FleetStartError as exc:
        raise FleetError(str(exc)) from exc
    finally:
        supervisor.stop()
    report = judged_report(tour_report(result, canceled), result, truth, world, oracle)
    report["recordings"] = recordings  # more than one where the recorder restarted
    report["map_seconds"] = round(map_seconds, 2)
    report["fleet_startup_seconds"] = round(startup, 2)
    report["fleet_seconds"] = round(time.monotonic() - started, 2)
    report["recording"] = str(record)
    return report
