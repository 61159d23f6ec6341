"""A fleet across hosts, on loopback: `orchard up --listen tls/...`, its access bundle copied to a
"ground station" run directory, `orchard station` connected over mutual TLS, and `orchard
status|run|cancel` through it; a CLI whose bundle is of another CA is refused; no private key
is readable by others, none is logged, and they go with the fleet."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from deploy import tls
from deploy.access import CLI_USER, auth_dir, find_credentials
from tests.conftest import free_port
from tests.e2e.conftest import last_json, orchard
from tests.e2e.fleet_helpers import FLEET_SIZE, alive_pids, fleet_status, missions_started
from tests.waiting import wait_for

pytestmark = [pytest.mark.e2e, pytest.mark.xdist_group("fleet_tls")]  # one fleet, one worker


@dataclass
class Hosts:
    fleet_run: Path  # the fleet host's run directory
    lan: str  # its router's TLS listener
    ground: Path  # the ground station host's run directory, with the bundle copied in
    station: str  # the station's loopback listener
    outputs: list[Path]  # what `orchard up` and `orchard station` printed

    def cli(self, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
        return orchard(*args, "--endpoint", self.station, "--run-dir", str(self.ground),
                       timeout=timeout)


def _start(args: list[str], cwd: Path, output: Path) -> subprocess.Popen:
    with output.open("w") as stream:
        return subprocess.Popen([sys.executable, "-m", "cli", *args], cwd=cwd, stdout=stream,
                                stderr=subprocess.STDOUT)


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> Iterator[Hosts]:
    cwd = tmp_path_factory.mktemp("tls")
    endpoint, lan = f"tcp/127.0.0.1:{free_port()}", f"tls/127.0.0.1:{free_port()}"
    fleet_run, ground = cwd / "run", cwd / "ground"
    outputs = [cwd / "up.out", cwd / "station.out"]
    up = _start(["up", "--endpoint", endpoint, "--listen", lan], cwd, outputs[0])
    station = None
    try:
        wait_for(lambda: len(alive_pids(fleet_status(endpoint, fleet_run))) == FLEET_SIZE, 90,
                 "the fleet up")
        shutil.copytree(auth_dir(fleet_run, lan), auth_dir(ground, lan))  # scp -rp, here
        listen = f"tcp/127.0.0.1:{free_port()}"
        station = _start(["station", "--connect", lan, "--listen", listen, "--run-dir",
                          str(ground)], cwd, outputs[1])
        wait_for(lambda: find_credentials(ground, listen, CLI_USER), 30, "the station up")
        yield Hosts(fleet_run, lan, ground, listen, outputs)
    finally:
        if station is not None:
            station.send_signal(signal.SIGTERM)
            station.wait(30)
        orchard("down", "--endpoint", endpoint, "--run-dir", str(fleet_run), timeout=60)
        up.wait(30)
    assert not list(fleet_run.rglob("*.key")), "a fleet start's keys outlive it"


def test_status_through_the_ground_station(hosts: Hosts) -> None:
    status = hosts.cli("status", "--json", timeout=60)
    assert status.returncode == 0, status.stderr
    services = last_json(status.stdout)["services"]
    assert len(services) == FLEET_SIZE and all(s["alive"] for s in services)


def test_a_mission_run_and_another_canceled_through_the_ground_station(hosts: Hosts) -> None:
    run = hosts.cli("run", "--tour", "--trees", "tree1", "--json", timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    report = last_json(run.stdout)
    assert [s["reached"] for s in report["stops"]] == [True] and not report["canceled"]

    before = missions_started(hosts.fleet_run)
    tour = subprocess.Popen([sys.executable, "-m", "cli", "run", "--tour", "--json",
                             "--endpoint", hosts.station, "--run-dir", str(hosts.ground)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: missions_started(hosts.fleet_run) > before, 60, "the tour under way")
    time.sleep(1.0)
    canceled = hosts.cli("cancel", "--json", timeout=60)
    assert canceled.returncode == 0, canceled.stderr
    out, err = tour.communicate(timeout=60)
    assert tour.returncode == 1, err[-2000:]
    assert last_json(out)["canceled"]


def test_a_remote_cli_reaches_the_fleet_over_tls_with_the_bundle(hosts: Hosts) -> None:
    status = orchard("status", "--json", "--endpoint", hosts.lan, "--run-dir", str(hosts.ground),
                     timeout=60)
    assert status.returncode == 0, status.stderr
    assert len(last_json(status.stdout)["services"]) == FLEET_SIZE


def test_a_cli_with_another_cas_certificate_is_refused(hosts: Hosts, tmp_path) -> None:
    stranger = tmp_path / "stranger"
    shutil.copytree(auth_dir(hosts.ground, hosts.lan), auth_dir(stranger, hosts.lan))
    other = tls.generate(tmp_path / "other", ["127.0.0.1"])
    for name in ("ca.pem", "client.pem", "client.key"):
        shutil.copy2(other.client.certificate.parent / name, auth_dir(stranger, hosts.lan))
    status = orchard("status", "--endpoint", hosts.lan, "--run-dir", str(stranger), timeout=60)
    assert status.returncode == 1 and "cannot connect" in status.stderr, status.stderr


def test_no_private_key_is_readable_by_others_nor_logged(hosts: Hosts) -> None:
    keys = sorted(hosts.fleet_run.rglob("*.key")) + sorted(hosts.ground.rglob("*.key"))
    # the router's and the client's made at the start, the bundle's copy, its copy on the station
    assert len(keys) == 4
    assert all(k.stat().st_mode & 0o777 == 0o600 for k in keys)
    bodies = {line for k in keys for line in k.read_text().splitlines()
              if line and not line.startswith("-----")}
    logs = [*hosts.outputs, *sorted((hosts.fleet_run / "logs").glob("*.log"))]
    for log in logs:
        text = log.read_text(errors="replace")
        assert "PRIVATE KEY" not in text, log
        assert not any(body in text for body in bodies), log
