"""Input quoted back small and read no further than its limit, whichever file or message it is."""

from __future__ import annotations

import pytest

from schemas.text import read_text_file, shorten


class _Refused(ValueError):
    pass


def test_short_text_is_kept_and_long_text_is_cut_with_a_count() -> None:
    assert shorten("abc", 3) == "abc"
    assert shorten("abcdef", 3) == "abc... (3 more characters)"
    assert shorten("a\tb", 3, quoted=True) == "'a\\tb'"
    assert shorten("a\tbcd", 3, quoted=True) == "'a\\tb'... (2 more characters)"


def test_a_file_is_read_up_to_its_limit_and_refused_by_name_beyond_it(tmp_path) -> None:
    path = tmp_path / "fleet.toml"
    path.write_bytes(b"x" * 2**20)
    assert len(read_text_file(path, 2**20, "fleet file", _Refused)) == 2**20
    path.write_bytes(b"x" * (2**20 + 1))
    with pytest.raises(_Refused, match=r"fleet\.toml: larger than 1 MiB, the limit of a fleet "
                                       "file"):
        read_text_file(path, 2**20, "fleet file", _Refused)


def test_an_unreadable_or_binary_file_is_refused_by_name(tmp_path) -> None:
    with pytest.raises(_Refused, match=r"absent\.json: cannot read"):
        read_text_file(tmp_path / "absent.json", 100, "world file", _Refused)
    binary = tmp_path / "bin"
    binary.write_bytes(b"ok\xff")
    with pytest.raises(_Refused, match=r"bin: not a UTF-8 text file \(byte 2 is 0xff\)"):
        read_text_file(binary, 100, "world file", _Refused)
