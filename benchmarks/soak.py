"""Soak: do client sessions leave memory behind in the fleet?

Starts the real fleet (`orchard up` in its own process, on a free port, in a temporary working
directory), then opens CLIENT_SESSIONS sessions one after another, each sending QUERIES queries
with PAYLOAD_BYTES of payload to every fleet queryable the CLI may ask (the answers are error
replies: what matters is what the payloads cost). Prints the resident memory of every fleet
process before and after and fails (exit 1) where one grew by more than LIMIT. The baseline is
the same run's own "before".

    python benchmarks/soak.py [--sessions 20] [--limit 0.10]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from deploy.access import CLI_USER, find_credentials
from deploy.client import SupervisorUnreachable, query_status
from fabric.config import free_endpoint
from fabric.session import open_client
from schemas.keys import Keys

ROBOT = "husky1"  # deploy/fleet.toml's
QUERIES = 10
PAYLOAD_BYTES = 10_000
REPO = Path(__file__).resolve().parent.parent


def resident_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for pid {pid}")


def wait_for_fleet(endpoint: str, run_dir: Path, timeout: float = 90.0) -> dict[str, int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        credentials = find_credentials(run_dir, endpoint, CLI_USER)
        if credentials is not None:
            try:
                status = query_status(endpoint, ROBOT, timeout=2.0, credentials=credentials)
                if status.services and all(s.alive for s in status.services):
                    return {s.name: s.pid for s in status.services if s.pid}
            except SupervisorUnreachable:
                pass
        time.sleep(0.5)
    raise RuntimeError(f"the fleet on {endpoint} was not up within {timeout:.0f} s")


def soak(endpoint: str, run_dir: Path, sessions: int) -> float:
    keys = Keys(ROBOT)
    targets = [keys.fleet_status, keys.navigate.get_result, keys.mission.get_result,
               keys.arm.get_result]
    payload = b"x" * PAYLOAD_BYTES
    credentials = find_credentials(run_dir, endpoint, CLI_USER)
    started = time.monotonic()
    for _ in range(sessions):
        transport = open_client([endpoint], credentials)
        try:
            for _ in range(QUERIES):
                for key in targets:
                    transport.query(key, payload, timeout=2.0)
        finally:
            transport.close()
    return time.monotonic() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=20)
    parser.add_argument("--limit", type=float, default=0.10, help="allowed growth (fraction)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as cwd:
        endpoint = free_endpoint()
        up = subprocess.Popen([sys.executable, "-m", "cli", "up",
                               "--endpoint", endpoint], cwd=cwd, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
        try:
            pids = {"supervisor": up.pid, **wait_for_fleet(endpoint, Path(cwd) / "run")}
            time.sleep(3.0)  # let start-up allocations settle
            before = {name: resident_mb(pid) for name, pid in pids.items()}
            seconds = soak(endpoint, Path(cwd) / "run", args.sessions)
            time.sleep(1.0)
            after = {name: resident_mb(pid) for name, pid in pids.items()}
        finally:
            up.terminate()
            up.wait(30)
    print(f"{args.sessions} client sessions x {QUERIES} rounds of 4 queries, "
          f"{PAYLOAD_BYTES} B payloads, in {seconds:.1f} s")
    grown = []
    for name in pids:
        change = (after[name] - before[name]) / before[name]
        print(f"  {name:12s} {before[name]:7.1f} MB -> {after[name]:7.1f} MB  ({change:+.1%})")
        if change > args.limit:
            grown.append(name)
    if grown:
        print(f"grew by more than {args.limit:.0%}: {', '.join(grown)}")
        return 1
    print(f"flat within {args.limit:.0%}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
