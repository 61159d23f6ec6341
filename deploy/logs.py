"""The services' log files under run/logs: opened for appending, and rotated by size.

A service writes its stdout and stderr straight into its log file (the supervisor hands it the
file descriptor), so the file cannot be renamed under it: rotation copies the file to
`<name>.log.1` (shifting older copies up to `.log.<MAX_LOG_BACKUPS>`) and truncates the original
in place, as logrotate's copytruncate does. That is safe only because the file is open with
O_APPEND: the service's next write lands at the new end, not at its old offset. A line written
between the copy and the truncation is lost; nothing else is.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path
from typing import IO

MAX_LOG_BYTES = 10 * 1024 * 1024  # per file: a service's log and its copies stay under 40 MiB
MAX_LOG_BACKUPS = 3


def open_log(path: Path, fresh: bool) -> IO[str]:
    """The log file for appending (O_APPEND, which rotation needs); `fresh` empties it first, as
    a fleet's first start of a service does."""
    if fresh:
        with path.open("w"):
            pass
    return path.open("a")


def rotate_log(path: Path, max_bytes: int | None = None, backups: int | None = None) -> bool:
    """Rotate `path` if it is larger than `max_bytes`; True if it did."""
    max_bytes = MAX_LOG_BYTES if max_bytes is None else max_bytes
    backups = MAX_LOG_BACKUPS if backups is None else backups
    try:
        if path.stat().st_size <= max_bytes:
            return False
    except FileNotFoundError:
        return False
    for index in range(backups - 1, 0, -1):
        older = _backup(path, index)
        if older.exists():
            os.replace(older, _backup(path, index + 1))
    if backups > 0:
        shutil.copyfile(path, _backup(path, 1))
    os.truncate(path, 0)
    return True


def _backup(path: Path, index: int) -> Path:
    return path.with_name(f"{path.name}.{index}")
