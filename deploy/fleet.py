"""The fleet file: which services run, in what order, with what configuration and restart policy."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import ConfigDict, Field, ValidationError, field_validator

from fabric.endpoint import check_endpoint
from schemas.base import Strict
from schemas.keys import check_name
from schemas.text import read_text_file
from schemas.world import describe_errors

_MODULE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")

RestartPolicy = Literal["always", "on-failure", "never"]


class _FleetModel(Strict):
    # strict: TOML already has types, so "5" for an int is a mistake in the file, not a coercion
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class RouterSpec(_FleetModel):
    listen: str = Field(default="tcp/127.0.0.1:7447", min_length=1)

    @field_validator("listen")
    @classmethod
    def _endpoint(cls, listen: str) -> str:
        return check_endpoint(listen)


class ServiceSpec(_FleetModel):
    module: str = Field(description="run as `python -m <module>`, e.g. services.sim")
    config: dict[str, Any] = {}
    restart: RestartPolicy = "on-failure"
    max_restarts: int = Field(default=5, ge=0, description="within restart_window_s, then failed")
    restart_window_s: float = Field(default=60.0, gt=0)
    backoff_s: float = Field(default=0.5, ge=0, description="first restart delay, then doubling")
    start_timeout_s: float = Field(default=20.0, gt=0)
    stop_timeout_s: float = Field(default=5.0, gt=0)
    enabled: bool = True

    @field_validator("module")
    @classmethod
    def _dotted_module(cls, module: str) -> str:
        if not _MODULE.match(module):
            raise ValueError(f"{module!r} is not a dotted Python module name")
        return module


class Fleet(_FleetModel):
    robot: str = "husky1"
    router: RouterSpec = RouterSpec()
    services: dict[str, ServiceSpec] = Field(min_length=1, description="in start order")

    @field_validator("robot")
    @classmethod
    def _robot_name(cls, robot: str) -> str:
        return check_name("robot id", robot)

    @field_validator("services")
    @classmethod
    def _service_names(cls, services: dict[str, ServiceSpec]) -> dict[str, ServiceSpec]:
        for name in services:
            check_name("service name", name)
        return services

    def enabled_services(self) -> dict[str, ServiceSpec]:
        return {name: spec for name, spec in self.services.items() if spec.enabled}


class FleetFileError(ValueError):
    """A fleet file that cannot be used, with a message that names what is wrong."""


def default_fleet_path() -> Path:
    return Path(__file__).resolve().parent / "fleet.toml"


MAX_FLEET_FILE_BYTES = 1024 * 1024


def load_fleet(path: str | Path) -> Fleet:
    path = Path(path)
    text = read_text_file(path, MAX_FLEET_FILE_BYTES, "fleet file", FleetFileError)
    return parse_fleet(text, source=str(path))


def parse_fleet(text: str, source: str = "fleet") -> Fleet:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise FleetFileError(f"{source}: not valid TOML ({exc})") from exc
    try:
        return Fleet.model_validate(data)
    except ValidationError as exc:
        raise FleetFileError(f"{source}: invalid fleet file\n{describe_errors(exc)}") from exc
