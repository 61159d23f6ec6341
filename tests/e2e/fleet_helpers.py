"""What the supervisor tests share: heartbeat fleets on free ports, and waiting on conditions."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

from deploy.access import CLI_USER, find_credentials
from deploy.client import SupervisorUnreachable, query_status
from deploy.fleet import Fleet, default_fleet_path, load_fleet
from schemas.mission import FleetStatus, ServiceState

HEARTBEAT = "tests.fleet_services.heartbeat"
FLEET_SIZE = len(load_fleet(default_fleet_path()).services)  # the real fleet's services
ROBOT = "fleettest"
T = TypeVar("T")


def heartbeat_fleet(endpoint: str, **services: dict[str, Any]) -> Fleet:
    """A fleet of heartbeats; each keyword is a service name and its spec's fields (config too)."""
    specs = {}
    for name, fields in services.items():
        fields = dict(fields)
        config = {"name": name, **fields.pop("config", {})}
        specs[name] = {"module": HEARTBEAT, "config": config, **fields}
    return Fleet.model_validate({"robot": ROBOT, "router": {"listen": endpoint},
                                 "services": specs})




def service(status: FleetStatus, name: str) -> ServiceState:
    return next(s for s in status.services if s.name == name)


def running(pid: int) -> bool:
    """True while `pid` is a live process (a zombie counts as gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def processes_mentioning(text: str) -> list[int]:
    """Live processes whose command line contains `text`: a fleet's endpoint finds its children."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if text in cmdline and running(int(entry.name)):
            found.append(int(entry.name))
    return found


def fleet_status(endpoint: str, run_dir: Path, robot: str = "husky1") -> FleetStatus | None:
    """The status of the fleet `orchard up` started on `endpoint`, asked with the CLI's
    credentials from its run directory; None until it answers."""
    credentials = find_credentials(run_dir, endpoint, CLI_USER)
    if credentials is None:
        return None
    try:
        return query_status(endpoint, robot, timeout=1.0, credentials=credentials)
    except SupervisorUnreachable:
        return None


def alive_pids(status: FleetStatus | None) -> dict[str, int]:
    return {s.name: s.pid for s in status.services if s.alive and s.pid} if status else {}


def missions_started(run_dir: Path) -> int:
    """How many missions the fleet's executor has begun (its log says `stop 1/N` for each): a
    signal or a kill timed from there, not from a CLI's start, finds the mission under way
    however long the CLI took to start."""
    log = Path(run_dir) / "logs" / "control.log"
    return log.read_text().count(" stop 1/") if log.exists() else 0
