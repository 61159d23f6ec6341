"""The fleet's router as the supervisor opens it (deploy.access): a connection without the fleet's
credentials is refused, and each user gets through only what its access control allows."""

from __future__ import annotations

import json
import re
import threading
import time
from collections.abc import Callable, Iterator

import pytest
import zenoh

from deploy.access import CLI_USER, REPLAY_USER, FleetAuth, service_user
from fabric.config import free_endpoint
from fabric.credentials import Credentials
from fabric.session import ConnectError, open_client
from fabric.transport import Reply, ZenohTransport
from schemas.failure import FailureCode
from schemas.keys import Keys, replayed
from tests.waiting import wait_for

pytestmark = pytest.mark.integration

ROBOT = "acl"
SERVICES = ("recorder", "sim", "localise", "navigation", "control")
KEYS = Keys(ROBOT)


class Fleet:
    def __init__(self, endpoint: str, auth: FleetAuth, router: ZenohTransport) -> None:
        self.endpoint, self.auth, self.router = endpoint, auth, router
        self._opened: list[ZenohTransport] = []

    def client(self, user: str | None, password: str | None = None) -> ZenohTransport:
        credentials = None
        if user is not None:
            credentials = Credentials(user, password or self.auth.credentials(user).password)
        transport = open_client([self.endpoint], credentials)
        self._opened.append(transport)
        return transport

    def service(self, name: str) -> ZenohTransport:
        return self.client(service_user(name))

    def close(self) -> None:
        for transport in reversed(self._opened):
            transport.close()
        self.router.close()
        self.auth.remove()


@pytest.fixture
def fleet(tmp_path) -> Iterator[Fleet]:
    endpoint = free_endpoint()
    auth = FleetAuth(ROBOT, SERVICES)
    fleet = Fleet(endpoint, auth, auth.open_router(tmp_path, endpoint))
    yield fleet
    fleet.close()


class Inbox:
    """What one subscription received, as payloads."""

    def __init__(self, transport: ZenohTransport, key: str) -> None:
        self.payloads: list[bytes] = []
        self._lock = threading.Lock()
        self._subscription = transport.subscribe(key, self._on_sample)

    def _on_sample(self, _: str, payload: bytes) -> None:
        with self._lock:
            self.payloads.append(payload)

    def __contains__(self, payload: bytes) -> bool:
        with self._lock:
            return payload in self.payloads


def delivered(send: Callable[[], None], inbox: Inbox, payload: bytes) -> None:
    """Send until `payload` arrives: a new subscription takes a moment to reach the router."""
    def arrived() -> bool:
        send()
        return payload in inbox
    wait_for(arrived, 10, f"{payload!r} delivered")


def answered(transport: ZenohTransport, key: str) -> list[Reply]:
    replies = transport.query(key, b"{}", timeout=1.0)
    return [r for r in replies if r.code is not FailureCode.TIMEOUT]


def _serve(transport: ZenohTransport, key: str, payload: bytes):
    return transport.serve(key, lambda k, _: Reply(k, payload, ok=True))


def test_a_connection_without_the_fleets_credentials_is_refused(fleet: Fleet) -> None:
    for user, password, who in ((None, None, "no credentials"),
                                (CLI_USER, "not-the-password", f"user '{CLI_USER}'"),
                                ("intruder", "whatever", "user 'intruder'")):
        with pytest.raises(ConnectError, match=re.escape(
                f"cannot connect to the router on {fleet.endpoint} with {who}: is the fleet up")):
            fleet.client(user, password)
    # A default Zenoh peer pointed at the router opens, but no link to the router is ever made:
    # what it publishes or asks reaches nobody.
    sim = fleet.service("sim")
    camera = _serve(sim, KEYS.camera_capture, b"frame")
    commands = Inbox(sim, KEYS.cmd_vel)
    navigation = fleet.service("navigation")
    delivered(lambda: navigation.publish(KEYS.cmd_vel, b"legit"), commands, b"legit")
    config = zenoh.Config()
    config.insert_json5("connect/endpoints", json.dumps([fleet.endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(config) as intruder:
        time.sleep(0.5)
        assert list(intruder.info.routers_zid()) == []
        intruder.put(KEYS.cmd_vel, b"intruder")
        assert list(intruder.get(KEYS.camera_capture, timeout=1.0)) == []
    assert b"intruder" not in commands
    camera.close()


def test_each_service_publishes_only_its_own_keys(fleet: Fleet) -> None:
    sim, navigation, recorder = (fleet.service(n) for n in ("sim", "navigation", "recorder"))
    at_sim = Inbox(sim, KEYS.cmd_vel)
    at_recorder = Inbox(recorder, "orchard/**")  # the recorder's default key
    delivered(lambda: sim.publish(KEYS.odom, b"pose"), at_recorder, b"pose")
    # sessions of their own: a session hands its own publications to its own subscribers
    for name in ("recorder", "control", "sim"):
        fleet.service(name).publish(KEYS.cmd_vel, b"spoofed")
    delivered(lambda: navigation.publish(KEYS.cmd_vel, b"legit"), at_sim, b"legit")
    # the recorder's copy goes its own way through the router: at the sim first, under load
    wait_for(lambda: b"legit" in at_recorder, 5, "the recorder's copy")
    time.sleep(0.3)
    assert b"spoofed" not in at_sim and b"spoofed" not in at_recorder


def test_the_true_pose_reaches_the_recorder_and_no_planner(fleet: Fleet) -> None:
    """The simulator's true pose is the judge's; the localiser, whose estimate every planner
    reads, reads only odometry and the scan."""
    sim, navigation, recorder = (fleet.service(n) for n in ("sim", "navigation", "recorder"))
    localise, control = fleet.service("localise"), fleet.service("control")
    truth_at = {name: Inbox(fleet.service(name), KEYS.base_truth)
                for name in ("localise", "navigation", "control")}
    at_recorder, odom_at_localise = Inbox(recorder, KEYS.base_truth), Inbox(localise, KEYS.odom)
    path_at_localise = Inbox(localise, KEYS.path)
    estimate_at = [Inbox(navigation, KEYS.base_state), Inbox(control, KEYS.base_state)]
    delivered(lambda: sim.publish(KEYS.base_truth, b"truth"), at_recorder, b"truth")
    delivered(lambda: sim.publish(KEYS.odom, b"odom"), odom_at_localise, b"odom")
    for inbox in estimate_at:
        delivered(lambda: localise.publish(KEYS.base_state, b"estimate"), inbox, b"estimate")
    navigation.publish(KEYS.path, b"path")
    time.sleep(0.3)
    assert not any(b"truth" in inbox for inbox in truth_at.values())
    assert b"path" not in path_at_localise


def test_each_service_serves_only_its_own_queryables(fleet: Fleet) -> None:
    sim, navigation, control = (fleet.service(n) for n in ("sim", "navigation", "control"))
    _serve(sim, KEYS.camera_capture, b"frame")
    _serve(navigation, KEYS.gripper, b"forged")  # sim's key
    replies = wait_for(lambda: answered(control, KEYS.camera_capture), 10, "camera answers")
    assert [r.payload for r in replies] == [b"frame"]
    assert answered(control, KEYS.gripper) == []


def test_only_the_cli_asks_the_supervisor_and_it_publishes_nothing(fleet: Fleet) -> None:
    shutdowns: list[str] = []

    def on_shutdown(key: str, _: bytes) -> Reply:
        shutdowns.append(key)
        return Reply(key, b"stopping", ok=True)

    fleet.router.serve(KEYS.fleet_shutdown, on_shutdown)
    for name in SERVICES:
        assert answered(fleet.service(name), KEYS.fleet_shutdown) == [], name
    assert answered(fleet.client(REPLAY_USER), KEYS.fleet_shutdown) == []
    assert shutdowns == []
    cli = fleet.client(CLI_USER)
    assert [r.payload for r in answered(cli, KEYS.fleet_shutdown)] == [b"stopping"]

    sim, navigation = fleet.service("sim"), fleet.service("navigation")
    at_sim = Inbox(sim, KEYS.cmd_vel)
    cli.publish(KEYS.cmd_vel, b"from the cli")
    delivered(lambda: navigation.publish(KEYS.cmd_vel, b"legit"), at_sim, b"legit")
    time.sleep(0.3)
    assert b"from the cli" not in at_sim


def test_liveliness_tokens_only_on_a_services_own_keys(fleet: Fleet) -> None:
    alive: list[str] = []
    fleet.router.watch_liveliness(KEYS.alive_any, lambda key, up: up and alive.append(key))
    # kept: a token is undeclared once nothing holds it
    forged = fleet.service("navigation").declare_token(KEYS.alive("control"))
    own = fleet.service("sim").declare_token(KEYS.alive("sim"))
    wait_for(lambda: KEYS.alive("sim") in alive, 10, "sim alive")
    time.sleep(0.3)
    assert alive == [KEYS.alive("sim")]
    assert fleet.client(CLI_USER).live_tokens(KEYS.alive_any) == [KEYS.alive("sim")]
    own.close()
    forged.close()


def test_replay_publishes_only_under_the_replay_prefix(fleet: Fleet) -> None:
    replay, cli, sim = fleet.client(REPLAY_USER), fleet.client(CLI_USER), fleet.service("sim")
    watched = Inbox(cli, replayed(KEYS.cmd_vel))
    at_sim = Inbox(sim, KEYS.cmd_vel)
    replay.publish(KEYS.cmd_vel, b"replayed live")
    delivered(lambda: replay.publish(replayed(KEYS.cmd_vel), b"replayed"), watched, b"replayed")
    delivered(lambda: fleet.service("navigation").publish(KEYS.cmd_vel, b"legit"), at_sim,
              b"legit")
    assert b"replayed live" not in at_sim
