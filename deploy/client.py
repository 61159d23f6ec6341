"""Talking to a running supervisor from another process: `orchard status` and `orchard down`."""

from __future__ import annotations

import time

from fabric.codec import decode
from fabric.config import zenoh_config
from fabric.node import error_text
from fabric.transport import Reply, ZenohTransport
from schemas.keys import Keys
from schemas.mission import FleetStatus

POLL_S = 0.1
TIMEOUT = b"Timeout"  # the error Zenoh replies with when a queryable did not answer in time


class SupervisorUnreachable(RuntimeError):
    """No supervisor answered on the endpoint."""


def query_status(endpoint: str, robot: str, timeout: float = 3.0) -> FleetStatus:
    """The fleet's status, from the supervisor listening on `endpoint`."""
    return _ask(endpoint, Keys(robot).fleet_status, timeout)


def request_shutdown(endpoint: str, robot: str, timeout: float = 30.0) -> FleetStatus:
    """Ask the supervisor to stop the fleet; returns its status once every service has stopped."""
    return _ask(endpoint, Keys(robot).fleet_shutdown, timeout)


def _ask(endpoint: str, key: str, timeout: float) -> FleetStatus:
    deadline = time.monotonic() + timeout
    transport = ZenohTransport(zenoh_config(connect=[endpoint]))
    try:
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise SupervisorUnreachable(f"no supervisor answered on {key} via {endpoint} "
                                            f"within {timeout:g} s: is the fleet up?")
            replies = transport.query(key, b"{}", remaining)
            answered = [r for r in replies if r.ok or r.payload != TIMEOUT]
            if answered:
                return _fleet_status(key, next((r for r in answered if r.ok), answered[0]))
            time.sleep(min(POLL_S, max(deadline - time.monotonic(), 0)))  # no route yet
    finally:
        transport.close()


def _fleet_status(key: str, reply: Reply) -> FleetStatus:
    if not reply.ok:
        raise SupervisorUnreachable(f"{key}: the supervisor refused: {error_text(reply.payload)}")
    return decode(FleetStatus, reply.payload)
