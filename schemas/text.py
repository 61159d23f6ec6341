"""Text from outside the fleet, read and quoted back so that a huge or broken input never makes a
huge message: a file read up to a size limit, UTF-8 that names the first bad byte, and the
shortening every error message that quotes input uses.
"""

from __future__ import annotations

from pathlib import Path


def shorten(text: str, limit: int, *, quoted: bool = False) -> str:
    """`text`, or its first `limit` characters and how many more there were; `quoted` shows it
    as a Python literal, so blanks and control characters can be seen."""
    shown = repr(text[:limit]) if quoted else text[:limit]
    if len(text) <= limit:
        return shown
    return f"{shown}... ({len(text) - limit} more characters)"


def read_text_file(path: Path, limit: int, what: str, error: type[Exception]) -> str:
    """The UTF-8 text of the file at `path`, read no further than `limit` bytes; `error` naming
    the file where it cannot be read, is larger (the limit of a `what`) or is not UTF-8."""
    try:
        with path.open("rb") as stream:
            data = stream.read(limit + 1)  # one byte more than allowed tells a file too large
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror})") from exc
    if len(data) > limit:
        raise error(f"{path}: larger than {limit // 2**20} MiB, the limit of a {what}")
    return _decode(data, path, error)


def _decode(data: bytes, path: Path, error: type[Exception]) -> str:
    """UTF-8 text, or `error` saying where the first byte that is not lies."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not a UTF-8 text file (byte {exc.start} is 0x{data[exc.start]:02x})"
                    ) from None
