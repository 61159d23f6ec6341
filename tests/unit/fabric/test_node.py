"""Node.request reads the replies the way Zenoh delivers them."""

from __future__ import annotations

import pytest

from fabric.memory import MemoryTransport
from fabric.node import Node, Rejected, RequestError, error_code
from fabric.transport import Reply, timeout_reply
from schemas.base import Header, Time
from schemas.failure import FailureCode
from schemas.keys import Keys
from schemas.mission import FleetRequest, FleetStatus, MissionResult


class TimeoutFirst(MemoryTransport):
    """Zenoh may list a slow queryable's Timeout error before another queryable's good reply."""

    def query(self, key: str, payload: bytes, timeout: float) -> list[Reply]:
        return [timeout_reply(key), *super().query(key, payload, timeout)]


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


class Silent(MemoryTransport):
    """Every query times out, as Zenoh's do when a queryable does not answer in time."""

    def query(self, key: str, payload: bytes, timeout: float) -> list[Reply]:
        return [timeout_reply(key)]


def _failure(transport: MemoryTransport, model: type = FleetStatus) -> RequestError:
    client = Node("cli", "r", transport)
    with pytest.raises(RequestError) as failed:
        client.request(client.keys.fleet_status, FleetRequest(), model, timeout=0.5)
    transport.close()
    return failed.value


def _serving(handler) -> MemoryTransport:
    transport = MemoryTransport()
    server = Node("supervisor", "r", transport)
    server.serve(server.keys.fleet_status, FleetRequest, handler)
    return transport


def test_a_failed_request_says_why_in_its_code() -> None:
    def refuse(_: FleetRequest) -> FleetStatus:
        raise Rejected("the fleet is stopping", FailureCode.BUSY)

    def status(_: FleetRequest) -> FleetStatus:
        return FleetStatus(header=Header(stamp=Time.now(), source="supervisor", sequence=0),
                           robot="r", services=[])

    assert _failure(MemoryTransport()).code is FailureCode.NO_REPLY  # nobody serves the key
    assert _failure(Silent()).code is FailureCode.TIMEOUT
    refused = _failure(_serving(refuse))
    assert refused.code is FailureCode.BUSY and "the fleet is stopping" in str(refused)
    assert _failure(_serving(status), model=MissionResult).code is FailureCode.BAD_REPLY


def test_a_request_that_does_not_decode_is_answered_bad_request() -> None:
    transport = _serving(lambda _: None)
    reply = transport.query(Keys("r").fleet_status, b'{"unknown": 1}', 2.0)[0]
    assert not reply.ok and error_code(reply) is FailureCode.BAD_REQUEST
    transport.close()
