"""Talking to a running supervisor from another process: `orchard status` and `orchard down`.

The router refuses a connection without the fleet's credentials, and only the CLI's user may ask
the supervisor anything: pass `deploy.access.find_credentials(run_dir, endpoint, CLI_USER)`.
"""

from __future__ import annotations

import time

from fabric.codec import decode
from fabric.credentials import Credentials
from fabric.node import error_text
from fabric.session import ConnectError, open_client
from fabric.transport import Reply, ZenohTransport
from schemas.failure import FailureCode
from schemas.keys import Keys
from schemas.mission import FleetStatus

POLL_S = 0.1


class SupervisorUnreachable(RuntimeError):
    """No supervisor answered on the endpoint."""


def query_status(endpoint: str, robot: str, timeout: float = 3.0,
                 credentials: Credentials | None = None) -> FleetStatus:
    """The fleet's status, from the supervisor listening on `endpoint`."""
    return _ask(endpoint, Keys(robot).fleet_status, timeout, credentials)


def request_shutdown(endpoint: str, robot: str, timeout: float = 30.0,
                     credentials: Credentials | None = None) -> FleetStatus:
    """Ask the supervisor to stop the fleet; returns its status once every service has stopped."""
    return _ask(endpoint, Keys(robot).fleet_shutdown, timeout, credentials)


def _ask(endpoint: str, key: str, timeout: float,
         credentials: Credentials | None) -> FleetStatus:
    deadline = time.monotonic() + timeout
    transport = _connect(endpoint, credentials, deadline)
    try:
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise SupervisorUnreachable(f"no supervisor answered on {key} via {endpoint} "
                                            f"within {timeout:g} s: is the fleet up?")
            replies = transport.query(key, b"{}", remaining)
            answered = [r for r in replies if r.code is not FailureCode.TIMEOUT]
            if answered:
                return _fleet_status(key, next((r for r in answered if r.ok), answered[0]))
            time.sleep(min(POLL_S, max(deadline - time.monotonic(), 0)))  # no route yet
    finally:
        transport.close()


def _connect(endpoint: str, credentials: Credentials | None, deadline: float) -> ZenohTransport:
    """A client session on the router, tried until `deadline` (a fleet may be starting)."""
    while True:
        try:
            return open_client([endpoint], credentials)
        except ConnectError as exc:
            if time.monotonic() + POLL_S > deadline:
                raise SupervisorUnreachable(str(exc)) from exc
            time.sleep(POLL_S)


def _fleet_status(key: str, reply: Reply) -> FleetStatus:
    if not reply.ok:
        raise SupervisorUnreachable(f"{key}: the supervisor refused: {error_text(reply.payload)}")
    return decode(FleetStatus, reply.payload)
