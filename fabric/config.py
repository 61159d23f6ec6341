"""Zenoh configuration: a file from deploy/zenoh, then explicit endpoint overrides."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import zenoh

ZENOH_DIR = Path(__file__).resolve().parent.parent / "deploy" / "zenoh"
PEER_CONFIG = ZENOH_DIR / "peer.json5"
ROUTER_CONFIG = ZENOH_DIR / "router.json5"


def zenoh_config(base: Path = PEER_CONFIG, *, connect: list[str] | None = None,
                 listen: list[str] | None = None) -> zenoh.Config:
    config = zenoh.Config.from_file(str(base))
    if connect is not None:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    if listen is not None:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    return config


def loopback(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def free_port() -> int:
    """A loopback TCP port free right now, for a router that must not collide with another."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_endpoint() -> str:
    return loopback(free_port())
