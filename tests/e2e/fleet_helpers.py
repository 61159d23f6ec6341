"""What the supervisor tests share: heartbeat fleets on free ports, and waiting on conditions."""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

from deploy.fleet import Fleet
from schemas.mission import FleetStatus, ServiceState

HEARTBEAT = "tests.fleet_services.heartbeat"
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
