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


def test_an_error_reply_quotes_a_bounded_amount() -> None:
    from fabric.node import MAX_ERROR_CHARS, Rejected, error_text

    transport = MemoryTransport()
    server, client = Node("supervisor", "r", transport), Node("cli", "r", transport)

    def refuse(_: FleetRequest) -> FleetStatus:
        raise Rejected("x" * 5_000_000)

    server.serve(server.keys.fleet_status, FleetRequest, refuse)
    reply = transport.query(client.keys.fleet_status, b"{}", 2.0)[0]
    text = error_text(reply.payload)
    assert not reply.ok and len(text) < MAX_ERROR_CHARS + 100
    assert text.endswith("(4998000 more characters)")
    transport.close()


def test_an_undecodable_request_lists_a_bounded_number_of_problems() -> None:
    from fabric.node import error_text
    from schemas.mission import MissionGoal

    transport = MemoryTransport()
    server = Node("control", "r", transport)
    server.serve("orchard/r/control/probe", MissionGoal, lambda goal: goal)
    body = ('{"tree_ids": [' + ", ".join(["1"] * 900) + "]}").encode()  # 900 wrong types
    text = error_text(transport.query("orchard/r/control/probe", body, 2.0)[0].payload)
    assert "tree_ids.0: Input should be a valid string" in text
    assert "tree_ids.19:" in text and "tree_ids.20:" not in text and "and 880 more" in text
    transport.close()
