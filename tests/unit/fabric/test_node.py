"""Node.request reads the replies the way Zenoh delivers them."""

from __future__ import annotations

from fabric.memory import MemoryTransport
from fabric.node import Node
from fabric.transport import Reply
from schemas.mission import FleetRequest, FleetStatus


class TimeoutFirst(MemoryTransport):
    """Zenoh may list a slow queryable's Timeout error before another queryable's good reply."""

    def query(self, key: str, payload: bytes, timeout: float) -> list[Reply]:
        return [Reply(key, b"Timeout", ok=False), *super().query(key, payload, timeout)]


def test_a_good_reply_wins_over_a_timeout_listed_before_it() -> None:
    transport = TimeoutFirst()
    server, client = Node("supervisor", "r", transport), Node("cli", "r", transport)
    server.serve(server.keys.fleet_status, FleetRequest,
                 lambda _: FleetStatus(header=server.header(server.keys.fleet_status),
                                       robot="r", services=[]))
    status = client.request(client.keys.fleet_status, FleetRequest(), FleetStatus, timeout=2.0)
    assert status.robot == "r"
    transport.close()
