"""Zenoh configuration: a file from deploy/zenoh, then endpoints, credentials and access control."""

from __future__ import annotations

import json
import socket
from pathlib import Path
from typing import Any

import zenoh

from fabric.credentials import Credentials, TlsFiles

ZENOH_DIR = Path(__file__).resolve().parent.parent / "deploy" / "zenoh"
CLIENT_CONFIG = ZENOH_DIR / "client.json5"
ROUTER_CONFIG = ZENOH_DIR / "router.json5"


def zenoh_config(base: Path = CLIENT_CONFIG, *, connect: list[str] | None = None,
                 listen: list[str] | None = None, credentials: Credentials | None = None,
                 users_file: Path | None = None, tls: TlsFiles | None = None,
                 access_control: dict[str, Any] | None = None) -> zenoh.Config:
    """`base` with these overrides: `credentials` to authenticate with (user/password, and
    their certificate on `tls/` links), `users_file` the `user:password` lines a router accepts
    (it then refuses any other connection), `tls` a router's certificate for its `tls/`
    listeners, `access_control` the router's rules (see deploy/access.py)."""
    config = zenoh.Config.from_file(str(base))
    if connect is not None:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    if listen is not None:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    usrpwd: dict[str, str] = {}
    if credentials is not None:
        usrpwd.update(user=credentials.user, password=credentials.password)
    if users_file is not None:
        usrpwd["dictionary_file"] = str(users_file)
    if usrpwd:
        config.insert_json5("transport/auth/usrpwd", json.dumps(usrpwd))
    if access_control is not None:
        config.insert_json5("access_control", json.dumps(access_control))
    client_tls = credentials.tls if credentials is not None else None
    if tls is not None or client_tls is not None:
        config.insert_json5("transport/link/tls", json.dumps(_mutual_tls(tls, client_tls)))
    return config


def _mutual_tls(listen: TlsFiles | None, connect: TlsFiles | None) -> dict[str, Any]:
    """Zenoh's `transport/link/tls`: both sides show a certificate signed by the fleet's CA
    (mTLS) and the connecting side checks the router's name against its certificate."""
    ca = listen.ca if listen is not None else connect.ca if connect is not None else None
    assert ca is not None, "a TLS listener or a TLS client"
    settings: dict[str, Any] = {"root_ca_certificate": str(ca), "enable_mtls": True,
                                "verify_name_on_connect": True}
    if listen is not None:
        settings.update(listen_certificate=str(listen.certificate),
                        listen_private_key=str(listen.private_key))
    if connect is not None:
        settings.update(connect_certificate=str(connect.certificate),
                        connect_private_key=str(connect.private_key))
    return settings


def loopback(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def free_port() -> int:
    """A loopback TCP port free right now, for a router that must not collide with another."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_endpoint() -> str:
    return loopback(free_port())
