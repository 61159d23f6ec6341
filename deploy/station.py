"""A ground station: a Zenoh router on another host that reaches a fleet's router over mutual TLS.

`orchard station --connect tls/HOST:PORT` runs one. It connects to the fleet with the fleet's
access bundle copied into its run directory (`auth/<endpoint>/`: the CLI's user and password,
the fleet CA's certificate, the client's certificate and key), so whatever crosses it reaches
the fleet as the CLI, under the fleet router's access control. The station's own CLIs
(`orchard status|run|cancel --endpoint <its listen>`) connect to it on loopback with credentials
it makes at each start, as a fleet's router does; it keeps no access control of its own (the
fleet's router decides).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import zenoh

from deploy.access import CLI_USER, FleetAuth, auth_dir, find_credentials
from fabric.config import ROUTER_CONFIG, zenoh_config
from fabric.credentials import CredentialsError
from fabric.endpoint import is_tls
from fabric.transport import ZenohTransport

log = logging.getLogger(__name__)

POLL_S = 0.05


class StationError(RuntimeError):
    """The station cannot start: no access bundle, or the fleet's router cannot be reached."""


class GroundStation:
    def __init__(self, connect: str, listen: str, run_dir: Path, robot: str) -> None:
        if not is_tls(connect):
            raise StationError(f"a ground station reaches the fleet over TLS only, not {connect}")
        self.connect, self.listen, self.run_dir = connect, listen, Path(run_dir)
        self.auth = FleetAuth(robot, [])  # its own CLI's and replay's, for its loopback
        self._transport: ZenohTransport | None = None

    def open(self, timeout: float) -> float:
        """Listen on loopback, connect to the fleet; returns the seconds until the fleet's
        router answered. StationError where it did not within `timeout`."""
        began = time.monotonic()
        try:
            fleet = find_credentials(self.run_dir, self.connect, CLI_USER)
        except CredentialsError as exc:
            raise StationError(str(exc)) from exc
        if fleet is None:
            raise StationError(f"no access bundle for {self.connect} in "
                               f"{auth_dir(self.run_dir, self.connect)}: copy it there from "
                               "the fleet's run directory (orchard up logs where it is)")
        with self.auth.users_file(self.run_dir) as users:
            try:
                self._transport = ZenohTransport(zenoh_config(
                    ROUTER_CONFIG, listen=[self.listen], connect=[self.connect],
                    users_file=users, credentials=fleet))
            except zenoh.ZError as exc:
                raise StationError(f"cannot open the station on {self.listen}: {exc}") from exc
        if not self._reached_fleet(began + timeout):
            self.close()
            raise StationError(f"the fleet's router on {self.connect} did not accept this "
                               f"station within {timeout:g} s: is the fleet up with "
                               "--listen there, and is the bundle from its current start?")
        self.auth.write(self.run_dir, self.listen)
        return time.monotonic() - began

    def close(self) -> None:
        transport, self._transport = self._transport, None
        if transport is not None:
            transport.close()
        self.auth.remove()

    def _reached_fleet(self, deadline: float) -> bool:
        assert self._transport is not None
        info = self._transport.session.info
        while not list(info.routers_zid()):
            if time.monotonic() > deadline:
                return False
            time.sleep(POLL_S)
        return True

    def __enter__(self) -> GroundStation:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
