"""The fleet's start and stop as the CLI does them: the launch's settings, the supervisor for
them, the fleet file, the CLI's credentials for a running fleet, and the reachability map a
fleet needs before it starts."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from pydantic import ValidationError
from rich.console import Console

from cli.errors import FleetError, InputError
from cli.world import default_world, surveyed_world
from deploy.access import CLI_USER, find_credentials
from deploy.client import query_status
from deploy.fleet import Fleet, FleetFileError, default_fleet_path, load_fleet
from deploy.supervisor import Supervisor
from fabric.credentials import Credentials, CredentialsError
from schemas.mission import FleetStatus
from schemas.world import describe_errors
from services.recorder.config import default_recording_path

RUN_DIR = Path("run")
JOURNAL_FILE = "mission-journal.json"  # the mission executor's (services/control/journal.py)
GUI_REAL_TIME_FACTOR = 1.0  # a window to watch: the world at its own pace
# The simulator gets the launch's world file; the planners (and perception, for its canopy
# record, and the localiser, for its map and start) only its surveyed part (no fruits).
PLANNERS = ("localise", "navigation", "harvest", "control", "perception")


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
        raise FleetError(with_hint(str(exc), credentials, run_dir, endpoint)) from exc


def cli_credentials(run_dir: Path, endpoint: str) -> Credentials | None:
    """The CLI's credentials for the fleet on `endpoint` that `orchard up` started with this
    run directory; None where there is none (the router will then refuse the connection)."""
    try:
        return find_credentials(run_dir, endpoint, CLI_USER)
    except CredentialsError as exc:
        raise InputError(str(exc)) from exc


def with_hint(message: str, credentials: Credentials | None, run_dir: Path,
               endpoint: str) -> str:
    if credentials is not None:
        return message
    return (f"{message}\n(no fleet credentials for {endpoint} under {run_dir}/auth: "
            "run this where `orchard up` runs, or give its --run-dir)")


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
