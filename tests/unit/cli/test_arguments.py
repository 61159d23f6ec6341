"""Bad arguments are refused by argparse before anything starts: exit status 2, the argument named
(issue 10 item 10)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest

from cli import argtypes, fleet, lifecycle, mission_client
from cli.main import main as orchard

UNCREATABLE = "/proc/orchard-no-such-dir/out.json"  # no process can create files under /proc


def _refused(argv: list[str], capsys, argument: str) -> str:
    with pytest.raises(SystemExit) as caught:
        orchard(argv)
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {argument}" in err, err
    assert "Traceback" not in err
    return err


@pytest.fixture
def nothing_starts(monkeypatch):
    """Fails the test if the fleet is started, a supervisor built or a session opened."""
    started: list[str] = []

    def refuse(*_a, **_k):
        started.append("started")
        raise AssertionError("the fleet must not start on bad input")

    for module, names in ((fleet, ("run_fleet", "request_shutdown")),
                          (lifecycle, ("Supervisor", "query_status", "default_world")),
                          (mission_client, ("open_client",))):
        for name in names:
            monkeypatch.setattr(module, name, refuse)
    return started


@pytest.mark.parametrize("command", ["status", "down", "up"])
@pytest.mark.parametrize("endpoint", ["garbage", "tcp/127.0.0.1:99999", "tcp/:7447",
                                      "tcp/127.0.0.1:7447/extra"])
def test_a_garbage_endpoint_is_refused_before_anything_starts(command, endpoint, capsys,
                                                               nothing_starts) -> None:
    _refused([command, "--endpoint", endpoint], capsys, "--endpoint")
    assert not nothing_starts


def test_run_and_demo_refuse_a_garbage_endpoint_too(capsys, nothing_starts) -> None:
    _refused(["run", "--tour", "--endpoint", "garbage"], capsys, "--endpoint")
    _refused(["demo", "--tour", "--endpoint", "garbage"], capsys, "--endpoint")


@pytest.mark.parametrize("text", ["tcp/127.0.0.1:7447", "tcp/localhost:1", "udp/10.0.0.2:65535",
                                  "tcp/[::1]:7447", "tls/fleet.example.org:7447"])
def test_good_endpoints_pass(text: str) -> None:
    assert argtypes.endpoint(text) == text


@pytest.mark.parametrize("seed", ["-1", "1.5", "x", str(2**63)])
def test_world_generate_refuses_a_bad_seed(tmp_path, capsys, seed: str) -> None:
    _refused(["world", "generate", "--seed", seed, "--out", str(tmp_path / "w.json")], capsys,
             "--seed")
    assert not (tmp_path / "w.json").exists()


def test_out_must_be_a_writable_file_path(tmp_path, capsys) -> None:
    _refused(["world", "generate", "--seed", "1", "--out", str(tmp_path)], capsys, "--out")
    a_file = tmp_path / "a-file"
    a_file.write_text("")
    _refused(["world", "generate", "--seed", "1", "--out", str(a_file / "w.json")], capsys,
             "--out")
    _refused(["world", "generate", "--seed", "1", "--out", UNCREATABLE], capsys, "--out")
    # a missing directory that can be made is fine: generate makes it
    deep = tmp_path / "new" / "dir" / "w.json"
    assert orchard(["world", "generate", "--seed", "1", "--out", str(deep)]) == 0
    assert deep.is_file()


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only directory")
def test_out_in_a_read_only_directory_is_refused(tmp_path, capsys) -> None:
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    _refused(["world", "generate", "--seed", "1", "--out", str(locked / "w.json")], capsys,
             "--out")


def test_map_and_plan_outputs_are_checked_too(tmp_path, capsys) -> None:
    _refused(["map", "show", "--out", str(tmp_path)], capsys, "--out")
    _refused(["map", "build", "--out", UNCREATABLE], capsys, "--out")
    _refused(["map", "verify", "--seed", "-3"], capsys, "--seed")
    _refused(["plan", "bases", "--fruits", "f.json", "--world", "w.json", "--plot",
              str(tmp_path)], capsys, "--plot")


@pytest.mark.parametrize("command", [["up"], ["demo", "--tour"]])
def test_record_into_an_unwritable_path_is_refused_before_the_fleet_starts(
        command, tmp_path, capsys, nothing_starts) -> None:
    _refused([*command, "--record", str(Path(UNCREATABLE).with_suffix(".mcap"))], capsys,
             "--record")
    _refused([*command, "--record", str(tmp_path)], capsys, "--record")
    existing = tmp_path / "old.mcap"
    existing.write_bytes(b"")
    err = _refused([*command, "--record", str(existing)], capsys, "--record")
    assert "never overwritten" in err
    assert not nothing_starts


@pytest.mark.parametrize("trees", [",", " , ", "a" * 65, "tree1,tree\x072"])
def test_a_tree_list_naming_no_usable_tree_is_refused(trees: str, capsys, nothing_starts) -> None:
    _refused(["run", "--tour", "--trees", trees], capsys, "--trees")


def test_tree_list_is_split_and_stripped() -> None:
    assert argtypes.tree_ids(" tree1, tree3 ,") == ["tree1", "tree3"]


def test_new_file_accepts_a_fresh_path_in_a_missing_directory(tmp_path) -> None:
    assert argtypes.new_file(str(tmp_path / "a" / "b.mcap")) == tmp_path / "a" / "b.mcap"
    with pytest.raises(argparse.ArgumentTypeError, match="is a directory"):
        argtypes.new_file(str(tmp_path))


def test_an_unusable_fleet_or_world_file_is_exit_2(tmp_path, capsys, nothing_starts) -> None:
    binary = tmp_path / "bin"
    binary.write_bytes(bytes(range(256)))
    assert orchard(["status", "--fleet", str(binary)]) == 2
    assert orchard(["up", "--world", str(binary)]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert err.count("not a UTF-8 text file") == 2 and "Traceback" not in err
    assert not nothing_starts


@pytest.mark.parametrize("argv", [["up", "--listen", "tcp/0.0.0.0:7450"],
                                  ["up", "--listen", "tls/nowhere"],
                                  ["station", "--connect", "tcp/10.0.0.5:7450"]])
def test_a_listener_or_station_for_other_hosts_takes_tls_only(argv, capsys,
                                                              nothing_starts) -> None:
    err = _refused(argv, capsys, argv[1])
    assert "tls/" in err or "endpoint" in err
    assert not nothing_starts


def test_a_station_without_the_fleets_bundle_says_where_to_put_it(tmp_path, capsys) -> None:
    code = orchard(["station", "--connect", "tls/10.0.0.5:7450", "--run-dir", str(tmp_path)])
    assert code == 1
    err = capsys.readouterr().err
    assert "no access bundle" in err and "tls_10.0.0.5_7" in err.replace("\n", "")
