"""The fleet's router on a LAN endpoint over mutual TLS (deploy/access.py, deploy/tls.py), and a
ground station's router reaching it (deploy/station.py): a client with the fleet's access bundle
gets what the CLI may get, any client without a certificate of this start's CA is refused, and
through the station the fleet's access control still decides."""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import serialization

from deploy import tls
from deploy.access import CLI_USER, FleetAuth, auth_dir, find_credentials, service_user
from deploy.station import GroundStation, StationError
from fabric.config import free_endpoint, free_port
from fabric.credentials import Credentials, CredentialsError
from fabric.session import ConnectError, open_client
from fabric.transport import Reply, ZenohTransport
from schemas.keys import Keys
from tests.waiting import wait_for

pytestmark = pytest.mark.integration

ROBOT = "tls"
KEYS = Keys(ROBOT)
SERVICES = ("recorder", "navigation", "control")


@dataclasses.dataclass
class Fleet:
    run_dir: Path
    lan: str
    auth: FleetAuth
    opened: list[ZenohTransport]
    control: ZenohTransport | None = None

    def bundle(self, into: Path) -> Path:
        """The access bundle copied, modes kept, to another host's run directory."""
        shutil.copytree(auth_dir(self.run_dir, self.lan), auth_dir(into, self.lan))
        return into

    def client(self, endpoint: str, credentials: Credentials | None) -> ZenohTransport:
        transport = open_client([endpoint], credentials)
        self.opened.append(transport)
        return transport


@pytest.fixture
def fleet(tmp_path) -> Iterator[Fleet]:
    """A router on loopback and on a TLS endpoint, serving the supervisor's status itself, with
    control serving the mission's goal and navigation its own (which the CLI may not ask)."""
    run_dir, lan = tmp_path / "fleet", f"tls/127.0.0.1:{free_port()}"
    auth = FleetAuth(ROBOT, SERVICES)
    loopback = free_endpoint()
    router = auth.open_router(run_dir, loopback, [lan])
    fleet = Fleet(run_dir, lan, auth, [router])
    router.serve(KEYS.fleet_status, lambda key, _: Reply(key, b'"status"', ok=True))
    fleet.control = control = fleet.client(loopback, auth.credentials(service_user("control")))
    control.serve(KEYS.mission.send_goal, lambda key, _: Reply(key, b'"goal"', ok=True))
    navigation = fleet.client(loopback, auth.credentials(service_user("navigation")))
    navigation.serve(KEYS.navigate.send_goal, lambda key, _: Reply(key, b'"nav"', ok=True))
    yield fleet
    for transport in reversed(fleet.opened):
        transport.close()
    auth.remove()


def _answers(transport: ZenohTransport, key: str) -> list[bytes]:
    return [r.payload for r in transport.query(key, b"{}", 2.0) if r.ok]


def _hears(fleet: Fleet, transport: ZenohTransport) -> bool:
    heard: list[bytes] = []
    transport.subscribe(KEYS.of("control", "news"), lambda _, payload: heard.append(payload))

    def delivered() -> bool:
        assert fleet.control is not None
        fleet.control.publish(KEYS.of("control", "news"), b"n")
        return bool(heard)

    return bool(wait_for(delivered, 5.0, "a publication of control's"))


def test_a_client_with_the_fleets_bundle_gets_what_the_cli_may_over_tls(fleet, tmp_path) -> None:
    remote = fleet.bundle(tmp_path / "remote")
    credentials = find_credentials(remote, fleet.lan, CLI_USER)
    assert credentials is not None and credentials.tls is not None
    client = fleet.client(fleet.lan, credentials)
    assert _answers(client, KEYS.fleet_status) == [b'"status"']
    assert _answers(client, KEYS.mission.send_goal) == [b'"goal"']
    assert _hears(fleet, client)
    assert _answers(client, KEYS.navigate.send_goal) == []  # the access control, as on loopback


def test_a_client_without_a_certificate_of_this_starts_ca_is_refused(fleet, tmp_path) -> None:
    cli = fleet.auth.credentials(CLI_USER)
    stranger = tls.generate(tmp_path / "stranger", ["127.0.0.1"])  # another CA, same names
    own = find_credentials(fleet.bundle(tmp_path / "remote"), fleet.lan, CLI_USER)
    assert own is not None and own.tls is not None
    refused = {
        "no certificate": cli,
        "another CA's certificate": dataclasses.replace(cli, tls=stranger.client),
        "another CA's certificate, trusting ours": dataclasses.replace(
            cli, tls=dataclasses.replace(stranger.client, ca=own.tls.ca)),
        "our certificate, trusting another CA": dataclasses.replace(
            cli, tls=dataclasses.replace(own.tls, ca=stranger.client.ca)),
        "our certificate, a wrong password": dataclasses.replace(own, password="not-it"),
    }
    for what, credentials in refused.items():
        with pytest.raises(ConnectError):
            fleet.client(fleet.lan, credentials)
            pytest.fail(f"connected with {what}")


def test_a_ground_station_routes_its_clis_to_the_fleet_under_the_fleets_rules(fleet,
                                                                             tmp_path) -> None:
    ground, listen = fleet.bundle(tmp_path / "ground"), free_endpoint()
    with GroundStation(fleet.lan, listen, ground, ROBOT) as station:
        station.open(10.0)
        credentials = find_credentials(ground, listen, CLI_USER)
        assert credentials is not None and credentials.tls is None  # loopback to the station
        cli = fleet.client(listen, credentials)
        assert _answers(cli, KEYS.fleet_status) == [b'"status"']
        assert _answers(cli, KEYS.mission.send_goal) == [b'"goal"']
        assert _hears(fleet, cli)
        assert _answers(cli, KEYS.navigate.send_goal) == []
        with pytest.raises(ConnectError):  # its loopback wants its own credentials
            fleet.client(listen, None)
    assert find_credentials(ground, listen, CLI_USER) is None  # gone with the station


def test_a_station_with_another_starts_bundle_is_refused_saying_so(fleet, tmp_path) -> None:
    ground = fleet.bundle(tmp_path / "ground")
    stale = tls.generate(tmp_path / "stale", ["127.0.0.1"])
    bundle = auth_dir(ground, fleet.lan)
    for name in ("ca.pem", "client.pem", "client.key"):
        shutil.copyfile(stale.client.certificate.parent / name, bundle / name)
    with pytest.raises(StationError, match="did not accept this station"):
        GroundStation(fleet.lan, free_endpoint(), ground, ROBOT).open(2.0)


def test_the_bundle_holds_no_key_but_the_clients_and_every_key_is_private(fleet,
                                                                          tmp_path) -> None:
    keys = sorted(fleet.run_dir.rglob("*.key"))
    assert [k.name for k in keys] == ["client.key", "client.key", "router.key"]
    assert all(k.stat().st_mode & 0o777 == 0o600 for k in keys)
    assert all(d.stat().st_mode & 0o777 == 0o700
               for d in (auth_dir(fleet.run_dir, fleet.lan), fleet.run_dir / "tls"))
    bundle = sorted(p.name for p in auth_dir(fleet.run_dir, fleet.lan).iterdir())
    assert bundle == ["ca.pem", "cli.json", "client.key", "client.pem", "replay.json"]
    # the CA's key signed and was dropped: no key on disk is the CA's
    ca = (fleet.run_dir / "tls" / "ca.pem").read_bytes()
    ca_public = x509.load_pem_x509_certificate(ca).public_key().public_bytes(
        serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo)
    for key in keys:
        private = serialization.load_pem_private_key(key.read_bytes(), password=None)
        assert private.public_key().public_bytes(
            serialization.Encoding.DER,
            serialization.PublicFormat.SubjectPublicKeyInfo) != ca_public


def test_a_client_key_others_can_read_is_refused_before_it_is_used(fleet, tmp_path) -> None:
    remote = fleet.bundle(tmp_path / "remote")
    (auth_dir(remote, fleet.lan) / "client.key").chmod(0o644)
    with pytest.raises(CredentialsError, match="chmod 600"):
        find_credentials(remote, fleet.lan, CLI_USER)


def test_the_fleets_files_go_when_its_router_does(tmp_path) -> None:
    auth = FleetAuth(ROBOT, SERVICES)
    lan = f"tls/127.0.0.1:{free_port()}"
    auth.open_router(tmp_path, free_endpoint(), [lan]).close()
    auth.remove()
    assert not list(tmp_path.rglob("*.key")) and not list(tmp_path.rglob("*.json"))


def test_a_ca_of_ones_own_serves_as_the_one_made_per_start(tmp_path) -> None:
    own = tls.generate(tmp_path / "pki", ["127.0.0.1"])  # as a site's own CA would issue them
    auth, lan = FleetAuth(ROBOT, SERVICES), f"tls/127.0.0.1:{free_port()}"
    router = auth.open_router(tmp_path / "fleet", free_endpoint(), [lan],
                              tls_dir=own.router.ca.parent)
    try:
        router.serve(KEYS.fleet_status, lambda key, _: Reply(key, b'"status"', ok=True))
        assert not (tmp_path / "fleet" / "tls").exists()  # nothing made: the site's are used
        credentials = find_credentials(tmp_path / "fleet", lan, CLI_USER)
        assert credentials is not None and credentials.tls is not None
        assert credentials.tls.ca.read_bytes() == own.client.ca.read_bytes()
        client = open_client([lan], credentials)
        try:
            assert _answers(client, KEYS.fleet_status) == [b'"status"']
        finally:
            client.close()
    finally:
        router.close()
        auth.remove()
    assert own.router.private_key.exists()  # the site's own files are never removed


def test_a_start_that_cannot_listen_leaves_no_key_behind(tmp_path) -> None:
    taken = free_endpoint()
    holder = FleetAuth(ROBOT, SERVICES)
    router = holder.open_router(tmp_path / "first", taken)
    try:
        second = FleetAuth(ROBOT, SERVICES)
        with pytest.raises(Exception):  # noqa: B017  # zenoh.ZError: the port is taken
            second.open_router(tmp_path / "second", taken, [f"tls/127.0.0.1:{free_port()}"])
        assert not list((tmp_path / "second").rglob("*.key"))
    finally:
        router.close()
        holder.remove()
