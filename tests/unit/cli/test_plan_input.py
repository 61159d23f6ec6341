"""`orchard plan bases` input checks: bad files are InputError (exit status 2), with a reason."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
from rich.console import Console

from cli.errors import InputError
from cli.main import main as orchard
from cli.plan import add_parsers, read_fruits
from services.harvest.reach.map_file import ARRAYS, urdf_sha256
from services.sim.worldgen import generate_world


def _run(*argv: str) -> int:
    parser = argparse.ArgumentParser()
    add_parsers(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["plan", "bases", *argv])
    return args.handler(args, Console(stderr=True))


@pytest.fixture
def world_file(tmp_path):
    path = tmp_path / "w.json"
    path.write_text(generate_world(1).model_dump_json())
    return path


def test_fruit_file_must_be_a_list(tmp_path, world_file):
    fruits = tmp_path / "f.json"
    fruits.write_text(json.dumps({"id": "a", "position": [0, 0, 1]}))
    with pytest.raises(InputError, match="expected a list"):
        _run("--fruits", str(fruits), "--world", str(world_file))


def test_nan_position_is_refused(tmp_path):
    fruits = tmp_path / "f.json"
    fruits.write_text('[{"id": "a", "position": [0.1, NaN, 1.0]}]')
    with pytest.raises(InputError, match="three finite numbers"):
        read_fruits(fruits)


def test_world_file_fruits_are_accepted(world_file):
    fruits = read_fruits(world_file)
    assert len(fruits) == len(generate_world(1).fruits) and fruits[0].tree_id


def test_map_for_another_robot_is_refused(tmp_path, world_file):
    fake = tmp_path / "other.npz"
    meta = {"urdf": "other.urdf", "urdf_sha256": "0" * 64}
    np.savez(fake, meta=np.array(json.dumps(meta)), **{name: np.zeros(1) for name in ARRAYS})
    fruits = tmp_path / "f.json"
    fruits.write_text('[{"id": "a", "position": [0.0, -0.6, 1.0]}]')
    with pytest.raises(InputError, match=r"built for other\.urdf"):
        _run("--fruits", str(fruits), "--world", str(world_file), "--map", str(fake))


def test_plan_json_line(tmp_path, world_file, capsys):
    fruits = tmp_path / "f.json"
    world = generate_world(1)
    fruits.write_text(json.dumps([{"id": f.id, "position": list(f.position)}
                                  for f in world.fruits[:6]]))
    assert _run("--fruits", str(fruits), "--world", str(world_file), "--json",
                "--plot", str(tmp_path / "p.png")) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert {"stations", "unreachable", "timing_ms"} <= set(result)
    assert {"total", "kd_lookup"} <= set(result["timing_ms"])
    station = result["stations"][0]
    assert set(station["base"]) == {"x", "y", "z", "yaw"}
    assert all(len(q) == 6 for q in station["grasp_joints"].values())
    assert (tmp_path / "p.png").stat().st_size > 0


def _fake_map(path, meta: dict):
    np.savez(path, meta=np.array(json.dumps(meta)), **{name: np.zeros(1) for name in ARRAYS})
    return path


@pytest.mark.parametrize(("content", "why"), [
    ('{"id": "a", "position": [0, 0, 1]}', "expected a list"),
    ('[{"id": "a", "position": [0.1, NaN, 1.0]}]', "three finite numbers"),
    ('[{"id": "a", "position": [0.1, true, 1.0]}]', "three finite numbers"),
])
def test_bad_fruit_files_exit_2(tmp_path, world_file, capsys, content, why):
    fruits = tmp_path / "f.json"
    fruits.write_text(content)
    assert orchard(["plan", "bases", "--fruits", str(fruits), "--world", str(world_file)]) == 2
    assert why in " ".join(capsys.readouterr().err.split())


@pytest.mark.parametrize(("meta", "why"), [
    ({"urdf": "other.urdf", "urdf_sha256": "0" * 64}, "built for other.urdf"),
    ({"urdf": "indy7_husky.urdf", "config": {"harvest_cone_deg": 60}}, "no number resolution"),
])
def test_bad_map_files_exit_2(tmp_path, world_file, capsys, meta, why):
    meta = {"urdf_sha256": urdf_sha256(), **meta}
    fruits = tmp_path / "f.json"
    fruits.write_text('[{"id": "a", "position": [0.0, -0.6, 1.0]}]')
    path = _fake_map(tmp_path / "m.npz", meta)
    assert orchard(["plan", "bases", "--fruits", str(fruits), "--world", str(world_file),
                    "--map", str(path)]) == 2
    assert why in " ".join(capsys.readouterr().err.split())
