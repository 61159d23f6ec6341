"""Who may do what on a fleet's fabric: credentials generated at every start, and the router's
access control.

Every process of the fleet is a Zenoh client of the supervisor's router and authenticates with a
user and password of its own (Zenoh's usrpwd: the router sends a nonce, the client answers with
an HMAC of its password, so the password itself never crosses the link). The router refuses a
connection without valid credentials, and its access control (default deny) lets through only:

- a service (user `service-<name>`): publish, serve queries, reply and declare liveliness tokens
  on its own keys `orchard/<robot>/<name>/**`, and be asked only there; subscribe to, watch and
  ask about the fleet's liveliness tokens and keys except the simulator's evaluation and
  calibration keys (the recorder: everything, it keeps the run; the localiser: only odometry,
  the scan and the tokens, READS); query only the services it
  drives (QUERIES: the mission executor asks navigation, harvest, perception and the simulator;
  harvest the simulator and perception; perception the simulator; of the simulator, never its
  evaluation and calibration keys), never the supervisor;
- the CLI (`cli`): subscribe to and watch `orchard/<robot>/**` and `replay/**`; query only the
  mission action and the supervisor; it publishes nothing, so it moves the robot only through a
  mission goal;
- replay (`replay`): publish under `replay/**` only, and ask which services are alive.

docs/ARCHITECTURE.md ("Who may do what on the fabric") lists every rule as a table, and a test
holds the two together.

The credentials live in `<run_dir>/auth/<endpoint>/<user>.json` (directory 0700, files 0600)
while the fleet runs; the router's `user:password` list exists only while the router opens.
A LAN listener (`tls/host:port`, deploy/tls.py) gets its own directory, the access bundle a
remote CLI or ground station copies: the CLI's and replay's credentials, the fleet CA's
certificate and the remote client's certificate and key.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from deploy import tls as fleet_tls
from fabric.config import ROUTER_CONFIG, zenoh_config
from fabric.credentials import (
    Credentials,
    CredentialsError,
    load_credentials,
    private_dir,
    write_private,
)
from fabric.endpoint import endpoint_host, is_tls
from fabric.transport import ZenohTransport
from schemas.keys import ALL, REPLAY_ALL, Keys

CLI_USER = "cli"
REPLAY_USER = "replay"
AUTH_DIR = "auth"
TLS_DIR = "tls"  # the router's certificate and key of a fleet start, beside auth/
REMOTE_USERS = (CLI_USER, REPLAY_USER)  # who may use a LAN listener

# The services a service may query: the mission executor drives navigation and harvest, asks
# the simulator for camera frames and perception for fruits; perception asks the simulator's
# camera for frames; harvest drives the arm and gripper and asks perception for fruits.
QUERIES = {"control": ("navigation", "sim", "perception", "harvest"), "perception": ("sim",),
           "harvest": ("sim", "perception")}
RECORDER = "recorder"  # subscribes to everything: the recording is for evaluation too
# The services that read less than every planning key: the localiser, only what its estimate is
# made of (wheel odometry and the scan) and who is alive.
READS = {"localise": lambda keys: [keys.alive_any, keys.odom, keys.scan]}

# What a client sends (ingress) and what the router hands it (egress), by Zenoh ACL message kind.
WRITE = ["put", "delete", "declare_queryable", "reply", "liveliness_token"]
READ = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]
DELIVER = ["put", "delete", "reply", "liveliness_token"]


def service_user(name: str) -> str:
    """The Zenoh user of the fleet's service `name` (prefixed: no service can be `cli`)."""
    return f"service-{name}"


def auth_dir(run_dir: Path, endpoint: str) -> Path:
    """Where the credentials of the fleet whose router listens on `endpoint` live."""
    return Path(run_dir) / AUTH_DIR / re.sub(r"[^A-Za-z0-9.-]", "_", endpoint)


def find_credentials(run_dir: Path, endpoint: str, user: str) -> Credentials | None:
    """`user`'s credentials for the fleet on `endpoint` started from `run_dir` (or its access
    bundle copied there), with the client certificate a `tls/` endpoint needs; None where there
    is no such fleet (or it was started from another directory)."""
    directory = auth_dir(run_dir, endpoint)
    path = directory / f"{user}.json"
    try:
        credentials = load_credentials(path)
    except CredentialsError:
        if not path.exists():
            return None
        # it appeared between the two looks (a fleet starting: written whole, write_private)
        credentials = load_credentials(path)
    if not is_tls(endpoint):
        return credentials
    certificate = fleet_tls.client_files(directory)
    missing = [p.name for p in (certificate.ca, certificate.certificate,
                                certificate.private_key) if not p.is_file()]
    if missing:
        raise CredentialsError(f"{directory}: {endpoint} is a TLS endpoint but "
                               f"{', '.join(missing)} is not there (copy the fleet's whole "
                               "access bundle)")
    if certificate.private_key.stat().st_mode & 0o077:
        raise CredentialsError(f"{certificate.private_key} is readable by other users: "
                               "`chmod 600` it (copy the bundle with its modes, scp -rp)")
    return replace(credentials, tls=certificate)


class FleetAuth:
    """The credentials of one fleet start: generated in memory, written out only once the router
    holds its endpoint (a failed start never overwrites a running fleet's files)."""

    def __init__(self, robot: str, services: Sequence[str]) -> None:
        self.robot = robot
        self.services = list(services)
        users = [service_user(name) for name in self.services] + [CLI_USER, REPLAY_USER]
        self._credentials = {user: Credentials(user, secrets.token_urlsafe(24))
                             for user in users}
        self.directory: Path | None = None
        self._made: list[Path] = []

    def credentials(self, user: str) -> Credentials:
        return self._credentials[user]

    def path(self, user: str) -> Path:
        if self.directory is None:
            raise RuntimeError("the fleet's credentials are not written yet")
        return self.directory / f"{user}.json"

    def access_control(self) -> dict[str, Any]:
        return access_control(self.robot, self.services)

    def open_router(self, run_dir: Path, endpoint: str, lan: Sequence[str] = (),
                    tls_dir: Path | None = None) -> ZenohTransport:
        """The fleet's router on `endpoint` and the `tls/` endpoints `lan` (mutual TLS with the
        certificates in `tls_dir`, or ones made for this start), refusing every connection
        without these credentials and applying their access control; then each user's file is
        written (only now that the endpoints are ours: a start that fails leaves a running
        fleet's files be). Raises zenoh.ZError where it cannot listen there, TlsSetupError
        where `tls_dir` lacks a file."""
        tls = self._certificates(run_dir, lan, tls_dir)
        try:
            with self.users_file(run_dir) as users:
                router = ZenohTransport(zenoh_config(ROUTER_CONFIG, listen=[endpoint, *lan],
                                                     users_file=users,
                                                     tls=tls.router if tls else None,
                                                     access_control=self.access_control()))
        except BaseException:
            self.remove()  # the certificates made for a start that did not happen
            raise
        try:
            self.write(run_dir, endpoint)
            for remote in lan:
                self.write_bundle(run_dir, remote, tls)
        except BaseException:
            router.close()
            self.remove()
            raise
        return router

    def _certificates(self, run_dir: Path, lan: Sequence[str],
                      tls_dir: Path | None) -> fleet_tls.FleetTls | None:
        plain = [e for e in lan if not is_tls(e)]
        if plain:
            raise fleet_tls.TlsSetupError(f"a LAN listener is TLS only, not {plain[0]}")
        if not lan:
            return None
        if tls_dir is not None:
            return fleet_tls.given(tls_dir)
        made = Path(run_dir) / TLS_DIR
        shutil.rmtree(made, ignore_errors=True)  # an earlier start's: its CA is refused now
        self._made.append(made)
        return fleet_tls.generate(made, [endpoint_host(e) for e in lan])

    @contextlib.contextmanager
    def users_file(self, run_dir: Path) -> Iterator[Path]:
        """The router's `user:password` list, in a 0600 file that exists only inside the
        `with` (Zenoh reads it once, when the router opens)."""
        parent = private_dir(Path(run_dir) / AUTH_DIR)
        fd, name = tempfile.mkstemp(prefix=".users-", dir=parent)  # mode 0600
        try:
            with os.fdopen(fd, "w") as stream:
                stream.writelines(f"{c.user}:{c.password}\n" for c in self._credentials.values())
            yield Path(name)
        finally:
            Path(name).unlink(missing_ok=True)

    def write(self, run_dir: Path, endpoint: str) -> Path:
        """Each user's credentials in its own 0600 file; returns the directory."""
        directory = self._write(run_dir, endpoint, self._credentials)
        self.directory = directory
        return directory

    def write_bundle(self, run_dir: Path, endpoint: str,
                     tls: fleet_tls.FleetTls | None) -> Path:
        """The access bundle of the LAN listener `endpoint`: the remote users' credentials and
        the client's certificate; returns its directory, the one to copy to another host."""
        directory = self._write(run_dir, endpoint,
                                {u: self._credentials[u] for u in REMOTE_USERS})
        if tls is not None:
            fleet_tls.copy_client(tls, directory)
        return directory

    def _write(self, run_dir: Path, endpoint: str,
               credentials: dict[str, Credentials]) -> Path:
        private_dir(Path(run_dir) / AUTH_DIR)  # the parent too: not even the names show
        directory = private_dir(auth_dir(run_dir, endpoint))
        self._made.append(directory)
        for user, user_credentials in credentials.items():
            write_private(directory / f"{user}.json", user_credentials.to_json())
        return directory

    def remove(self) -> None:
        """Every file this start wrote: credentials, bundles, the certificates it made."""
        made, self._made, self.directory = self._made, [], None
        for directory in made:
            shutil.rmtree(directory, ignore_errors=True)


def access_control(robot: str, services: Iterable[str]) -> dict[str, Any]:
    """The router's `access_control` for this fleet: default deny, one policy per user."""
    keys = Keys(robot)
    services = list(services)
    fleet = keys.of("**")
    grants: dict[str, list[tuple[str, list[str], list[str]]]] = {}
    for name in services:
        own = [keys.of(name, "**")]
        grants[service_user(name)] = [
            ("ingress", WRITE, own),
            ("ingress", READ, _readable(keys, name, services)),
            ("egress", DELIVER, [ALL]),
            ("egress", ["query"], own),
        ]
        targets = [key for other in QUERIES.get(name, ()) if other in services
                   for key in _served(keys, other)]
        if targets:
            grants[service_user(name)].append(("ingress", ["query"], targets))
    asked = [*keys.mission.queryables, keys.fleet_status, keys.fleet_shutdown]
    grants[CLI_USER] = [
        ("ingress", READ, [fleet, REPLAY_ALL]),
        ("ingress", ["query"], asked),
        ("egress", DELIVER, [fleet, REPLAY_ALL]),
        # a ground station's router routes the CLI's queries only to queryables it was told of
        ("egress", ["declare_queryable"], asked),
    ]
    grants[REPLAY_USER] = [
        ("ingress", ["put", "delete"], [REPLAY_ALL]),
        ("ingress", ["liveliness_query"], [ALL]),
        ("egress", ["liveliness_token"], [ALL]),
    ]
    rules, subjects, policies = [], [], []
    for user, user_grants in grants.items():
        ids = []
        for index, (flow, messages, key_exprs) in enumerate(user_grants):
            ids.append(f"{user}/{index}")
            rules.append({"id": ids[-1], "permission": "allow", "flows": [flow],
                          "messages": messages, "key_exprs": key_exprs})
        subjects.append({"id": user, "usernames": [user]})
        policies.append({"id": user, "rules": ids, "subjects": [user]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def _readable(keys: Keys, name: str, services: Sequence[str]) -> list[str]:
    if name == RECORDER:
        return [ALL]
    if name in READS:
        return READS[name](keys)
    return _planning_keys(keys, services)


def _planning_keys(keys: Keys, services: Sequence[str]) -> list[str]:
    """What a service other than the recorder may subscribe to: every service's keys but the
    simulator's evaluation and calibration ones (ground truth is for the judge alone)."""
    return [keys.alive_any, *(key for name in services for key in _served(keys, name))]


def _served(keys: Keys, name: str) -> list[str]:
    if name != "sim":
        return [keys.of(name, "**")]
    return [keys.of("sim", "*"), keys.of("sim", "camera", "**"), keys.of("sim", "arm", "**")]
