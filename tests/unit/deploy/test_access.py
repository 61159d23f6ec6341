"""The fleet's credentials on disk and its access-control rules, without a network."""

from __future__ import annotations

import ipaddress
import json
import shutil
import stat
import string
from pathlib import Path

import pytest
from cryptography import x509

from deploy import tls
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
SERVICES = ("recorder", "sim", "localise", "perception", "navigation", "harvest", "control")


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
        elif name == "localise":  # what its estimate is made of, never the truth
            assert subscribable == {"orchard/husky1/*/alive", "orchard/husky1/sim/odom",
                                    "orchard/husky1/sim/scan"}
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


def test_a_credentials_path_before_they_are_written_is_an_error() -> None:
    auth = FleetAuth("husky1", ("sim",))
    with pytest.raises(RuntimeError, match=r"^the fleet's credentials are not written yet$"):
        auth.path(CLI_USER)


def test_an_endpoints_directory_keeps_letters_digits_dots_and_dashes() -> None:
    assert auth_dir(Path("/run"), "tls/[::1]:7450") == Path("/run/auth/tls____1__7450")
    assert auth_dir(Path("/run"), "tcp/Fleet-Host.Example:7447") == Path(
        "/run/auth/tcp_Fleet-Host.Example_7447")


def test_each_password_is_24_random_bytes_in_url_safe_base64() -> None:
    auth = FleetAuth("husky1", ("sim",))
    for user in (service_user("sim"), CLI_USER, REPLAY_USER):
        password = auth.credentials(user).password
        assert len(password) == 32  # 24 bytes, 4 characters for each 3
        assert set(password) <= set(string.ascii_letters + string.digits + "-_")


def test_a_fleets_access_control_is_that_of_its_robot_and_services() -> None:
    auth = FleetAuth("husky7", ("sim", "control"))
    assert auth.access_control() == access_control("husky7", ["sim", "control"])
    rules = _grants(auth.access_control(), service_user("sim"))
    assert _keys(rules, "ingress", "put") == {"orchard/husky7/sim/**"}


def test_each_users_policy_is_named_after_it() -> None:
    acl = access_control("husky1", ("sim", "control"))
    assert [p["id"] for p in acl["policies"]] == [
        "service-sim", "service-control", CLI_USER, REPLAY_USER]
    assert [s["id"] for s in acl["subjects"]] == [
        "service-sim", "service-control", CLI_USER, REPLAY_USER]


def test_removing_files_already_gone_is_no_error(tmp_path) -> None:
    auth = FleetAuth("husky1", ("sim",))
    directory = auth.write(tmp_path, ENDPOINT)
    shutil.rmtree(directory)
    auth.remove()
    assert auth.directory is None


class StandInRouter:
    """Records what the router would open with: its Zenoh settings and the users file's lines
    (read while it exists, as Zenoh reads it once, at open)."""

    opened: list[StandInRouter] = []
    fail: BaseException | None = None

    def __init__(self, config) -> None:
        if StandInRouter.fail is not None:
            raise StandInRouter.fail
        self.mode = json.loads(config.get_json("mode"))
        self.listen = json.loads(config.get_json("listen/endpoints"))
        users = Path(json.loads(config.get_json("transport/auth/usrpwd"))["dictionary_file"])
        self.users_file, self.users = users, users.read_text().splitlines()
        self.tls = json.loads(config.get_json("transport/link/tls"))
        self.access_control = json.loads(config.get_json("access_control"))
        self.closed = False
        StandInRouter.opened.append(self)

    def close(self) -> None:
        self.closed = True


def _as_given(read: object, given: object) -> bool:
    """Whether Zenoh's settings `read` back hold `given` (Zenoh adds its defaults beside)."""
    if isinstance(given, dict):
        return isinstance(read, dict) and all(k in read and _as_given(read[k], v)
                                              for k, v in given.items())
    if isinstance(given, list):
        return isinstance(read, list) and len(read) == len(given) and all(
            _as_given(r, g) for r, g in zip(read, given, strict=True))
    return read == given


@pytest.fixture
def router(monkeypatch):
    monkeypatch.setattr(StandInRouter, "opened", [])
    monkeypatch.setattr(StandInRouter, "fail", None)
    monkeypatch.setattr("deploy.access.ZenohTransport", StandInRouter)
    return StandInRouter


LAN = "tls/127.0.0.1:7450"


def test_the_router_listens_with_the_users_and_rules_and_then_their_files_are_written(
        tmp_path, router) -> None:
    auth = FleetAuth("husky1", ("sim", "control"))
    opened = auth.open_router(tmp_path, ENDPOINT)
    assert router.opened == [opened] and opened.listen == [ENDPOINT]
    assert opened.mode == "router"  # fabric's router settings, not a client's
    users = (service_user("sim"), service_user("control"), CLI_USER, REPLAY_USER)
    assert sorted(opened.users) == sorted(f"{u}:{auth.credentials(u).password}" for u in users)
    assert not opened.users_file.exists()
    assert _as_given(opened.access_control, access_control("husky1", ["sim", "control"]))
    assert opened.tls["listen_certificate"] is None  # Zenoh's default: no TLS settings
    assert auth.directory == auth_dir(tmp_path, ENDPOINT)
    assert sorted(p.name for p in auth.directory.iterdir()) == sorted(f"{u}.json" for u in users)
    assert not (tmp_path / "tls").exists()  # no LAN listener, no certificates


def test_a_lan_listener_gets_this_starts_certificates_and_an_access_bundle(tmp_path,
                                                                          router) -> None:
    (tmp_path / "tls").mkdir()
    (tmp_path / "tls" / "stale.pem").write_text("an earlier start's")
    auth = FleetAuth("husky1", ("sim",))
    opened = auth.open_router(tmp_path, ENDPOINT, lan=[LAN])
    assert opened.listen == [ENDPOINT, LAN]
    made = tmp_path / "tls"
    assert sorted(p.name for p in made.iterdir()) == [
        "ca.pem", "client.key", "client.pem", "router.key", "router.pem"]
    assert opened.tls["listen_certificate"] == str(made / "router.pem")
    assert opened.tls["listen_private_key"] == str(made / "router.key")
    assert opened.tls["root_ca_certificate"] == str(made / "ca.pem")
    router_names = x509.load_pem_x509_certificate((made / "router.pem").read_bytes()).extensions \
        .get_extension_for_class(x509.SubjectAlternativeName).value
    assert router_names.get_values_for_type(x509.IPAddress) == [
        ipaddress.ip_address("127.0.0.1")]
    bundle = auth_dir(tmp_path, LAN)
    assert sorted(p.name for p in bundle.iterdir()) == [
        "ca.pem", "cli.json", "client.key", "client.pem", "replay.json"]
    assert (bundle / "client.pem").read_bytes() == (made / "client.pem").read_bytes()
    found = find_credentials(tmp_path, LAN, CLI_USER)
    assert found is not None and found.password == auth.credentials(CLI_USER).password
    auth.remove()
    assert not made.exists() and not bundle.exists() and not auth_dir(tmp_path,
                                                                      ENDPOINT).exists()


def test_a_lan_listener_with_ones_own_certificates_uses_them_and_leaves_them(tmp_path,
                                                                           router) -> None:
    own = tmp_path / "own"
    tls.generate(own, ["127.0.0.1"])
    auth = FleetAuth("husky1", ("sim",))
    opened = auth.open_router(tmp_path / "run", ENDPOINT, lan=[LAN], tls_dir=own)
    assert opened.tls["listen_certificate"] == str(own / "router.pem")
    assert not (tmp_path / "run" / "tls").exists()
    bundle = auth_dir(tmp_path / "run", LAN)
    assert (bundle / "client.key").read_bytes() == (own / "client.key").read_bytes()
    auth.remove()
    assert sorted(p.name for p in own.iterdir()) == [
        "ca.pem", "client.key", "client.pem", "router.key", "router.pem"]


def test_a_plain_lan_listener_is_refused_before_anything_is_made(tmp_path, router) -> None:
    auth = FleetAuth("husky1", ("sim",))
    with pytest.raises(tls.TlsSetupError) as caught:
        auth.open_router(tmp_path, ENDPOINT, lan=[LAN, "tcp/0.0.0.0:7451"])
    assert str(caught.value) == "a LAN listener is TLS only, not tcp/0.0.0.0:7451"
    assert router.opened == [] and not (tmp_path / "tls").exists()


def test_a_router_that_cannot_listen_leaves_no_file_behind(tmp_path, router) -> None:
    router.fail = OSError("address in use")
    auth = FleetAuth("husky1", ("sim",))
    with pytest.raises(OSError, match="address in use"):
        auth.open_router(tmp_path, ENDPOINT, lan=[LAN])
    assert not (tmp_path / "tls").exists() and not auth_dir(tmp_path, ENDPOINT).exists()
    assert list((tmp_path / "auth").iterdir()) == []  # nor the users file


def test_files_that_cannot_be_written_close_the_router_and_leave_none(tmp_path, router,
                                                                     monkeypatch) -> None:
    auth = FleetAuth("husky1", ("sim",))

    def full(*_) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(auth, "write_bundle", full)
    with pytest.raises(OSError, match="disk full"):
        auth.open_router(tmp_path, ENDPOINT, lan=[LAN])
    assert [r.closed for r in router.opened] == [True]
    assert not (tmp_path / "tls").exists() and not auth_dir(tmp_path, ENDPOINT).exists()
    assert auth.directory is None


def _bundle(tmp_path) -> Path:
    made = tls.generate(tmp_path / "tls", ["127.0.0.1"])
    return FleetAuth("husky1", ("sim",)).write_bundle(tmp_path, LAN, made)


def test_a_tls_endpoints_credentials_come_with_the_bundles_certificate(tmp_path) -> None:
    bundle = _bundle(tmp_path)
    found = find_credentials(tmp_path, LAN, CLI_USER)
    assert found is not None and found.user == CLI_USER
    assert found.tls == tls.client_files(bundle)
    assert found.tls.private_key == bundle / "client.key"


def test_a_tls_bundle_without_its_certificate_names_what_is_missing(tmp_path) -> None:
    bundle = _bundle(tmp_path)
    (bundle / "ca.pem").unlink()
    (bundle / "client.key").unlink()
    with pytest.raises(CredentialsError) as caught:
        find_credentials(tmp_path, LAN, CLI_USER)
    assert str(caught.value) == (f"{bundle}: {LAN} is a TLS endpoint but ca.pem, client.key is "
                                 "not there (copy the fleet's whole access bundle)")


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o660, 0o610])
def test_a_client_key_others_may_read_is_refused(tmp_path, mode) -> None:
    bundle = _bundle(tmp_path)
    (bundle / "client.key").chmod(mode)
    with pytest.raises(CredentialsError) as caught:
        find_credentials(tmp_path, LAN, CLI_USER)
    assert str(caught.value) == (f"{bundle / 'client.key'} is readable by other users: "
                                 "`chmod 600` it (copy the bundle with its modes, scp -rp)")


@pytest.mark.parametrize("mode", [0o600, 0o400, 0o700])
def test_a_client_key_only_its_owner_may_read_is_taken(tmp_path, mode) -> None:
    bundle = _bundle(tmp_path)
    (bundle / "client.key").chmod(mode)
    found = find_credentials(tmp_path, LAN, REPLAY_USER)
    assert found is not None and found.tls is not None
