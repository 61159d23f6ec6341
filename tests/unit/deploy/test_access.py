"""The fleet's credentials on disk and its access-control rules, without a network."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from deploy.access import (
    CLI_USER,
    REPLAY_USER,
    FleetAuth,
    access_control,
    auth_dir,
    find_credentials,
    service_user,
)
from fabric.credentials import CredentialsError, load_credentials

ENDPOINT = "tcp/127.0.0.1:7447"
SERVICES = ("recorder", "sim", "perception", "navigation", "harvest", "control")


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_every_start_has_new_passwords_for_every_user() -> None:
    first, second = FleetAuth("husky1", SERVICES), FleetAuth("husky1", SERVICES)
    users = [*map(service_user, SERVICES), CLI_USER, REPLAY_USER]
    for user in users:
        assert first.credentials(user).user == user
        assert len(first.credentials(user).password) >= 32
        assert first.credentials(user) != second.credentials(user)
    assert len({first.credentials(u).password for u in users}) == len(users)
    assert "password='***'" in repr(first.credentials(CLI_USER))
    assert first.credentials(CLI_USER).password not in repr(first.credentials(CLI_USER))


def test_credentials_files_are_private_and_go_with_the_fleet(tmp_path) -> None:
    auth = FleetAuth("husky1", SERVICES)
    assert find_credentials(tmp_path, ENDPOINT, CLI_USER) is None
    directory = auth.write(tmp_path, ENDPOINT)
    assert directory == auth_dir(tmp_path, ENDPOINT) and ":" not in directory.name
    assert _mode(directory) == 0o700 and _mode(directory.parent) == 0o700
    for user in (*map(service_user, SERVICES), CLI_USER, REPLAY_USER):
        assert _mode(auth.path(user)) == 0o600
        assert load_credentials(auth.path(user)) == auth.credentials(user)
    assert find_credentials(tmp_path, ENDPOINT, CLI_USER) == auth.credentials(CLI_USER)
    assert find_credentials(tmp_path, "tcp/127.0.0.1:7448", CLI_USER) is None
    auth.remove()
    assert not directory.exists()
    assert find_credentials(tmp_path, ENDPOINT, CLI_USER) is None


def test_a_broken_credentials_file_is_an_error_not_an_absence(tmp_path) -> None:
    auth = FleetAuth("husky1", SERVICES)
    auth.write(tmp_path, ENDPOINT)
    auth.path(CLI_USER).write_text("{not json")
    with pytest.raises(CredentialsError, match="not a credentials file"):
        find_credentials(tmp_path, ENDPOINT, CLI_USER)


def test_the_routers_user_list_exists_only_while_it_opens(tmp_path) -> None:
    auth = FleetAuth("husky1", ("sim",))
    with auth.users_file(tmp_path) as users:
        assert _mode(users) == 0o600
        lines = users.read_text().splitlines()
    assert not users.exists()
    assert sorted(lines) == sorted(f"{u}:{auth.credentials(u).password}"
                                   for u in (service_user("sim"), CLI_USER, REPLAY_USER))


def _grants(acl: dict, user: str) -> list[dict]:
    policy = next(p for p in acl["policies"] if p["subjects"] == [user])
    subject = next(s for s in acl["subjects"] if s["id"] == user)
    assert subject["usernames"] == [user]
    return [r for r in acl["rules"] if r["id"] in policy["rules"]]


def _keys(rules: list[dict], flow: str, message: str) -> set[str]:
    return {k for r in rules if flow in r["flows"] and message in r["messages"]
            for k in r["key_exprs"]}


def test_access_control_denies_by_default_and_allows_each_user_its_own() -> None:
    acl = access_control("husky1", SERVICES)
    assert acl["enabled"] and acl["default_permission"] == "deny"
    assert all(r["permission"] == "allow" for r in acl["rules"])
    for name in SERVICES:
        rules = _grants(acl, service_user(name))
        for message in ("put", "delete", "declare_queryable", "reply", "liveliness_token"):
            assert _keys(rules, "ingress", message) == {f"orchard/husky1/{name}/**"}, message
        assert _keys(rules, "egress", "query") == {f"orchard/husky1/{name}/**"}
        subscribable = _keys(rules, "ingress", "declare_subscriber")
        if name == "recorder":
            assert subscribable == {"orchard/**"}  # the recording keeps everything
        else:  # ground truth and calibration are for the judge alone
            assert "orchard/husky1/sim/*" in subscribable and "orchard/**" not in subscribable
            assert not any("evaluation" in k or "calibration" in k or k.endswith("sim/**")
                           for k in subscribable)
    assert _keys(_grants(acl, service_user("control")), "ingress", "query") == {
        "orchard/husky1/navigation/**", "orchard/husky1/sim/*", "orchard/husky1/sim/camera/**",
        "orchard/husky1/sim/arm/**", "orchard/husky1/perception/**",
        "orchard/husky1/harvest/**"}  # it drives navigation and harvest, looks, asks
    sim = {"orchard/husky1/sim/*", "orchard/husky1/sim/camera/**", "orchard/husky1/sim/arm/**"}
    assert _keys(_grants(acl, service_user("perception")), "ingress", "query") == sim
    assert _keys(_grants(acl, service_user("harvest")), "ingress", "query") == {
        *sim, "orchard/husky1/perception/**"}  # the arm, the gripper, the fruits
    for name in ("sim", "navigation", "recorder"):
        assert _keys(_grants(acl, service_user(name)), "ingress", "query") == set(), name
    cli = _grants(acl, CLI_USER)
    assert _keys(cli, "ingress", "put") == set()  # the CLI moves the robot only by a goal
    assert _keys(cli, "ingress", "query") == {
        "orchard/husky1/control/mission/_action/send_goal",
        "orchard/husky1/control/mission/_action/cancel_goal",
        "orchard/husky1/control/mission/_action/get_result",
        "orchard/husky1/supervisor/status", "orchard/husky1/supervisor/shutdown"}
    replay = _grants(acl, REPLAY_USER)
    assert _keys(replay, "ingress", "put") == {"replay/**"}
    assert _keys(replay, "ingress", "query") == set()
    assert len({r["id"] for r in acl["rules"]}) == len(acl["rules"])
