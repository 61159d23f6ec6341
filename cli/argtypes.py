"""Argument types for the `orchard` command line: a bad value is an argparse error (exit 2)."""

from __future__ import annotations

import argparse
import os
import tempfile
from functools import partial
from pathlib import Path

from pydantic import ValidationError

from fabric.endpoint import check_endpoint, is_tls
from schemas.mission import MissionGoal
from schemas.text import shorten
from schemas.world import MAX_SEED, describe_errors

# A value quoted back in an error: at most 80 characters of it, its blanks and control characters
# shown.
_quote = partial(shorten, limit=80, quoted=True)


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def pace(text: str) -> float:
    """A real-time factor: sim seconds per wall second, 0 for unpaced."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0 <= value <= 1000:
        raise argparse.ArgumentTypeError(f"must be 0 (unpaced) or up to 1000, got {text}")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def percentile(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0.0 <= value <= 100.0:
        raise argparse.ArgumentTypeError(f"must be a number in 0..100, got {text}")
    return value


def weights(text: str) -> tuple[float, float, float]:
    """Index weights HI:RI:MI (`5:3:2`; `0:1:0` is RI alone): three numbers, none negative, not
    all zero."""
    parts = text.split(":")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or min(values) < 0 or sum(values) <= 0:
        raise argparse.ArgumentTypeError(f"{_quote(text)}: weights are HI:RI:MI, three numbers "
                                         "none negative and not all zero, e.g. 5:3:2")
    return values  # type: ignore[return-value]


def existing_file(text: str) -> Path:
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"no such file: {text}")
    return path


def endpoint(text: str) -> str:
    """A Zenoh endpoint, `<protocol>/<host>:<port>` (e.g. tcp/127.0.0.1:7447)."""
    try:
        return check_endpoint(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def tls_endpoint(text: str) -> str:
    """A `tls/<host>:<port>` endpoint: the only kind a fleet listens on for other hosts."""
    checked = endpoint(text)
    if not is_tls(checked):
        raise argparse.ArgumentTypeError(f"{text!r}: a listener for other hosts is TLS only "
                                         "(tls/<host>:<port>)")
    return checked


def seed(text: str) -> int:
    """A random seed: an integer in 0..2^63-1 (numpy takes no negative seed)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{_quote(text)} is not an integer") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer in 0..2^63-1, got {_quote(text)}")
    return value


MAX_SEED_LIST = 10_000


def seeds(text: str) -> list[int]:
    """Seeds as `A-B` (inclusive), `A,B,C`, or a mix (`1,5-9`): each a seed, at most
    MAX_SEED_LIST of them, none twice."""
    found: list[int] = []
    for part in text.split(","):
        low, dash, high = part.strip().partition("-")
        first = seed(low)
        last = seed(high) if dash else first
        if last < first or last - first >= MAX_SEED_LIST:
            raise argparse.ArgumentTypeError(f"{_quote(part)}: a range A-B needs A <= B and at "
                                             f"most {MAX_SEED_LIST} seeds")
        found.extend(range(first, last + 1))
    if len(found) > MAX_SEED_LIST or len(set(found)) != len(found):
        raise argparse.ArgumentTypeError(f"{_quote(text)}: at most {MAX_SEED_LIST} seeds, each "
                                         "once")
    return found


def output_file(text: str) -> Path:
    """A file to write (or overwrite): not a directory, in a directory that exists and is
    writable or can be created."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{_quote(text)} is a directory, not a file")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{_quote(text)} is not writable")
    _check_parent(path, text)
    return path


def new_file(text: str) -> Path:
    """A file to create that must not exist yet (a recording is never overwritten)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{_quote(text)} is a directory, not a file")
    if path.exists() or path.is_symlink():
        raise argparse.ArgumentTypeError(f"{_quote(text)} exists: a recording is never "
                                         "overwritten; remove it or choose another name")
    _check_parent(path, text)
    return path


def tree_ids(text: str) -> list[str]:
    """Comma-separated tree ids, as a mission goal takes them: at least one."""
    ids = [t.strip() for t in text.split(",") if t.strip()]
    if not ids:
        raise argparse.ArgumentTypeError("no tree id given: name at least one, or leave out "
                                         "--trees to visit every tree")
    try:
        MissionGoal(tree_ids=ids)
    except ValidationError as exc:
        raise argparse.ArgumentTypeError(describe_errors(exc, limit=3).strip()) from None
    return ids


def _check_parent(path: Path, text: str) -> None:
    """The nearest existing ancestor must be a directory this process can create files in."""
    parent = path.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"cannot create {_quote(text)}: {parent} is not a "
                                         "directory")
    try:  # os.access says yes to root on /proc and other places no file can be made
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot create {_quote(text)}: {parent} is not "
                                         f"writable ({exc.strerror})") from None
