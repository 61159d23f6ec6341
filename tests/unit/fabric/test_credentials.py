"""Credentials files: private from the first byte, read back or refused by name; a service whose
credentials file cannot be read exits with status 2 before it opens a session."""

from __future__ import annotations

import stat

import pytest

from fabric.credentials import (
    ENV_VAR,
    Credentials,
    CredentialsError,
    credentials_from_environment,
    load_credentials,
    write_private,
)
from fabric.service import run_service
from schemas.base import Strict


def test_written_private_and_read_back(tmp_path) -> None:
    path = tmp_path / "sim.json"
    path.write_text("old")
    path.chmod(0o644)
    write_private(path, Credentials("service-sim", "s3cret").to_json())
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert load_credentials(path) == Credentials("service-sim", "s3cret")


def test_a_missing_or_malformed_file_is_refused_by_name(tmp_path) -> None:
    with pytest.raises(CredentialsError, match="cannot read"):
        load_credentials(tmp_path / "absent.json")
    (tmp_path / "bad.json").write_text('{"user": "cli"}')
    with pytest.raises(CredentialsError, match=r"bad\.json"):
        load_credentials(tmp_path / "bad.json")


def test_the_environment_names_the_file(tmp_path, monkeypatch) -> None:
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert credentials_from_environment() is None
    path = tmp_path / "c.json"
    write_private(path, Credentials("cli", "pw").to_json())
    monkeypatch.setenv(ENV_VAR, str(path))
    assert credentials_from_environment() == Credentials("cli", "pw")


class _Config(Strict):
    pass


def test_a_service_with_unreadable_credentials_exits_2(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "absent.json"))

    def never(*_: object) -> None:
        raise AssertionError("the service was built")

    assert run_service("probe", _Config, never, argv=["--connect", "tcp/127.0.0.1:1"]) == 2
    assert "absent.json" in capsys.readouterr().err
