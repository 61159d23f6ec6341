"""The fleet file: the real one loads, and every mistake names its field."""

from __future__ import annotations

import pytest

from deploy.fleet import Fleet, FleetFileError, default_fleet_path, load_fleet, parse_fleet

TWO_SERVICES = """
robot = "r1"
[router]
listen = "tcp/127.0.0.1:7999"
[services.first]
module = "tests.fleet_services.heartbeat"
config = { name = "first", rate_hz = 20 }
[services.second]
module = "tests.fleet_services.heartbeat"
restart = "always"
max_restarts = 2
"""


def test_real_fleet_starts_recorder_first_with_its_policies() -> None:
    fleet = load_fleet(default_fleet_path())
    assert list(fleet.services) == ["recorder", "sim", "localise", "perception", "navigation",
                                    "harvest", "control"]
    policies = {name: spec.restart for name, spec in fleet.services.items()}
    assert policies == {"recorder": "always", "sim": "on-failure", "localise": "always",
                        "perception": "always",
                        "navigation": "always", "harvest": "on-failure",
                        "control": "on-failure"}
    assert all(spec.module == f"services.{name}" for name, spec in fleet.services.items())


def test_fleet_keeps_file_order_and_defaults() -> None:
    fleet = parse_fleet(TWO_SERVICES)
    assert fleet.robot == "r1" and fleet.router.listen == "tcp/127.0.0.1:7999"
    assert list(fleet.services) == ["first", "second"]
    first, second = fleet.services["first"], fleet.services["second"]
    assert first.config == {"name": "first", "rate_hz": 20}
    assert (first.restart, first.max_restarts, first.backoff_s) == ("on-failure", 5, 0.5)
    assert (second.restart, second.max_restarts) == ("always", 2)


def test_disabled_services_are_left_out() -> None:
    fleet = parse_fleet(TWO_SERVICES + "enabled = false\n")
    assert list(fleet.enabled_services()) == ["first"]


@pytest.mark.parametrize(("addition", "field"), [
    ("restrat = 'always'\n", "services.second.restrat"),
    ("start_timeout_s = 'soon'\n", "services.second.start_timeout_s"),
    ("stop_timeout_s = -1\n", "services.second.stop_timeout_s"),
    ("enabled = 'yes'\n", "services.second.enabled"),
])
def test_bad_service_field_is_named(addition: str, field: str) -> None:
    with pytest.raises(FleetFileError, match=field.replace(".", r"\.")):
        parse_fleet(TWO_SERVICES + addition)


def test_bad_restart_value_names_the_field_and_choices() -> None:
    text = TWO_SERVICES.replace('restart = "always"', 'restart = "sometimes"')
    with pytest.raises(FleetFileError, match=r"services\.second\.restart: .*'on-failure'"):
        parse_fleet(text)


def test_unknown_top_level_field_is_named() -> None:
    with pytest.raises(FleetFileError, match=r"robots: Extra inputs"):
        parse_fleet('robots = "r2"\n' + TWO_SERVICES)


@pytest.mark.parametrize(("text", "message"), [
    ('[services.a]\nmodule = "not a module"\n', r"services\.a\.module: .*dotted"),
    ('[services."bad name"]\nmodule = "m"\n', r"service name 'bad name'"),
    ('robot = "a/b"\n[services.a]\nmodule = "m"\n', r"robot: .*robot id"),
    ('robot = "r"\n', r"services: Field required"),
    ("[services.a\n", r"not valid TOML"),
])
def test_malformed_fleets_are_explained(text: str, message: str) -> None:
    with pytest.raises(FleetFileError, match=message):
        parse_fleet(text)


def test_missing_file_is_named(tmp_path) -> None:
    with pytest.raises(FleetFileError, match=r"nowhere\.toml: cannot read"):
        load_fleet(tmp_path / "nowhere.toml")


def test_fleet_model_is_strict() -> None:
    with pytest.raises(ValueError, match="restart_window_s"):
        Fleet.model_validate({"services": {"a": {"module": "m", "restart_window_s": "60"}}})


@pytest.mark.parametrize("content", [bytes(range(256)), TWO_SERVICES.encode("utf-16"),
                                     b'robot = "\xe9"\n'])
def test_a_binary_or_non_utf8_fleet_file_is_a_fleet_file_error(tmp_path, content: bytes) -> None:
    path = tmp_path / "fleet.toml"
    path.write_bytes(content)
    with pytest.raises(FleetFileError, match=r"fleet\.toml: not a UTF-8 text file"):
        load_fleet(path)


@pytest.mark.parametrize("listen", ["garbage", "tcp/127.0.0.1", "tcp/127.0.0.1:0",
                                    "tcp/127.0.0.1:70000", "carrier-pigeon/host:7447",
                                    "tcp/300.1.1.1:7447", "tcp/exa mple:7447"])
def test_a_bad_router_endpoint_is_named(listen: str) -> None:
    text = TWO_SERVICES.replace("tcp/127.0.0.1:7999", listen)
    with pytest.raises(FleetFileError, match=r"router\.listen: "):
        parse_fleet(text)
