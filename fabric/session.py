"""Opening a client session on a fleet's router: every process but the supervisor's is one (each
service, the CLI, a replay), and each is refused the same way when it cannot get in."""

from __future__ import annotations

import zenoh

from fabric.config import zenoh_config
from fabric.credentials import Credentials
from fabric.transport import ZenohTransport


class ConnectError(RuntimeError):
    """No router answered on the endpoints, or it refused these credentials."""


def open_client(connect: list[str] | None, credentials: Credentials | None) -> ZenohTransport:
    """A Zenoh client session on the router at `connect`, authenticated with `credentials` (None:
    none, which a fleet's router refuses)."""
    try:
        return ZenohTransport(zenoh_config(connect=connect, credentials=credentials))
    except zenoh.ZError as exc:
        where = ", ".join(connect) if connect else "no endpoint"
        who = f"user {credentials.user!r}" if credentials else "no credentials"
        raise ConnectError(f"cannot connect to the router on {where} with {who}: is the fleet "
                           "up? (a fleet's router refuses every connection without its "
                           "credentials)") from exc
