"""Zenoh endpoints as the fleet writes them: `<protocol>/<host>:<port>`, checked before use.

Zenoh itself refuses a malformed endpoint only when a session opens, with an error that does not
say which argument or field was wrong; `check_endpoint` says it up front.
"""

from __future__ import annotations

import ipaddress
import re

PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
MAX_ENDPOINT_LENGTH = 300

_ENDPOINT = re.compile(r"(?P<protocol>[^/]*)/(?P<host>\[[^\]]*\]|[^:/\[\]]*):(?P<port>[^:]*)")
_LABEL = re.compile(r"[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?")
_SHAPE = "expected <protocol>/<host>:<port>, e.g. tcp/127.0.0.1:7447"


def check_endpoint(text: str) -> str:
    """`text` if it is a Zenoh endpoint this project can use; ValueError saying why otherwise."""
    if len(text) > MAX_ENDPOINT_LENGTH:
        raise ValueError(f"endpoint longer than {MAX_ENDPOINT_LENGTH} characters")
    match = _ENDPOINT.fullmatch(text)
    if match is None:
        raise ValueError(f"{text!r} is not an endpoint: {_SHAPE}")
    protocol, host, port = match.group("protocol", "host", "port")
    if protocol not in PROTOCOLS:
        raise ValueError(f"{text!r}: protocol {protocol!r} is not one of {', '.join(PROTOCOLS)}")
    if not _valid_host(host):
        raise ValueError(f"{text!r}: {host!r} is not an IP address or host name")
    if not (port.isascii() and port.isdigit() and 1 <= int(port) <= 65535):
        raise ValueError(f"{text!r}: port must be a number in 1..65535, got {port!r}")
    return text


def _valid_host(host: str) -> bool:
    if host.startswith("["):
        try:
            ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            return False
        return True
    if host.replace(".", "").isdigit():  # looks like an IPv4 address: must be one
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            return False
        return True
    return 0 < len(host) <= 253 and all(_LABEL.fullmatch(label) for label in host.split("."))


def is_tls(endpoint: str) -> bool:
    return endpoint.startswith("tls/")


def endpoint_host(endpoint: str) -> str:
    """The host of a checked endpoint: `tls/10.0.0.5:7450` -> `10.0.0.5`, `tls/[::1]:7450` ->
    `[::1]`."""
    match = _ENDPOINT.fullmatch(check_endpoint(endpoint))
    assert match is not None  # check_endpoint accepted it
    return match.group("host")
