"""Zenoh user/password credentials: one per fleet process, in files only their owner can read.

The supervisor generates them at every fleet start (deploy/access.py); a service finds its own
through the file named by `ORCHARD_CREDENTIALS` (a path, never the secret itself, so neither
`ps` nor the service's log shows it), the CLI through the fleet's run directory.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

ENV_VAR = "ORCHARD_CREDENTIALS"
PRIVATE_FILE = 0o600
PRIVATE_DIR = 0o700


class CredentialsError(ValueError):
    """A credentials file that cannot be read or is not one."""


@dataclass(frozen=True)
class TlsFiles:
    """A TLS identity in files: the CA that signs the other side's certificate, this side's
    certificate, and its private key (0600)."""

    ca: Path
    certificate: Path
    private_key: Path


@dataclass(frozen=True)
class Credentials:
    """What a client shows the fleet's router: a user and password, and over a `tls/` endpoint
    a certificate too."""

    user: str
    password: str
    tls: TlsFiles | None = None

    def __repr__(self) -> str:  # never the password, even in a traceback
        return f"Credentials(user={self.user!r}, password='***', tls={self.tls!r})"

    def to_json(self) -> str:
        return json.dumps({"user": self.user, "password": self.password})


def load_credentials(path: str | Path) -> Credentials:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        return Credentials(user=str(data["user"]), password=str(data["password"]))
    except OSError as exc:
        raise CredentialsError(f"{path}: cannot read credentials ({exc.strerror})") from exc
    except (ValueError, KeyError, TypeError) as exc:
        raise CredentialsError(f"{path}: not a credentials file ({exc})") from exc


def credentials_from_environment() -> Credentials | None:
    """The credentials in the file `ORCHARD_CREDENTIALS` names; None where it is not set."""
    path = os.environ.get(ENV_VAR)
    return load_credentials(path) if path else None


def write_private(path: Path, text: str) -> None:
    """Write `text` to a file that only its owner can read or write (0600 from the start: no
    moment when it is readable by others), whole or not at all: a reader polling for it (the
    CLI while a fleet starts) never finds it empty."""
    temp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0)
    fd = os.open(temp, flags, PRIVATE_FILE)
    try:
        with os.fdopen(fd, "w") as stream:
            os.fchmod(fd, PRIVATE_FILE)  # a file that existed keeps its mode otherwise
            stream.write(text)
        os.replace(temp, path)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise


def private_dir(path: Path) -> Path:
    """`path` as a directory only its owner can enter (made, or its mode set), for credentials
    and keys."""
    path.mkdir(parents=True, exist_ok=True, mode=PRIVATE_DIR)
    path.chmod(PRIVATE_DIR)
    return path
