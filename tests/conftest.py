"""Fixtures shared by every tier: free loopback ports and Zenoh sessions on them."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from fabric.config import ROUTER_CONFIG, free_port, loopback, zenoh_config
from fabric.node import Node
from fabric.transport import ZenohTransport


@pytest.fixture
def zenoh_endpoint() -> Iterator[str]:
    """A Zenoh router on a free loopback port, as the supervisor runs it."""
    endpoint = loopback(free_port())
    router = ZenohTransport(zenoh_config(ROUTER_CONFIG, listen=[endpoint]))
    yield endpoint
    router.close()


@pytest.fixture
def make_node(zenoh_endpoint: str) -> Iterator:
    """Factory for nodes that are peers of the router; all are closed at the end."""
    opened: list[tuple[Node, ZenohTransport]] = []

    def make(name: str, robot: str = "test") -> Node:
        transport = ZenohTransport(zenoh_config(connect=[zenoh_endpoint]))
        node = Node(name, robot, transport)
        opened.append((node, transport))
        return node

    yield make
    for node, transport in opened:
        node.close()
        transport.close()
