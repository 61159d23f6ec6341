"""A reduced reachability map (0.16 m voxels, 12 orientations): honesty, indices, files, CLI."""

from __future__ import annotations

import argparse
import json
import shutil

import cv2
import numpy as np
import pytest
from rich.console import Console

from cli.errors import InputError
from cli.map import add_parsers
from services.harvest.arm.collision import collision_checker
from services.harvest.arm.kinematics import arm_kinematics, rotation_from_quaternion
from services.harvest.reach import cache
from services.harvest.reach import map_file as rmap_module
from services.harvest.reach.build import build_map, honest_mask
from services.harvest.reach.cache import load_or_build_map
from services.harvest.reach.config import MapConfig
from services.harvest.reach.map_file import MapFileError, load_map
from services.harvest.reach.verify import verify_map
from tests.unit.services.harvest.reach.conftest import SMALL


def test_reduced_map_shapes_and_counts(small_map):
    a = small_map.arrays
    v, k = a["reachable"].shape
    assert (v, k) == (17 * 17 * 9, 12)
    assert a["joints"].shape == (v, k, 6) and a["pose_quaternion"].shape == (v, k, 4)
    assert 0.05 < a["reachable"].mean() < 0.5
    assert np.isnan(a["joints"][~a["reachable"]]).all()
    assert np.isfinite(a["joints"][a["reachable"]]).all()


def test_stored_solutions_are_honest(small_map):
    a = small_map.arrays
    voxel, orientation = np.nonzero(a["reachable"])
    pick = np.random.default_rng(0).choice(len(voxel), 300, replace=False)
    voxel, orientation = voxel[pick], orientation[pick]
    rotations = rotation_from_quaternion(a["pose_quaternion"][voxel, orientation].astype(float))
    ok = honest_mask(arm_kinematics(), collision_checker(), a["joints"][voxel, orientation],
                     a["pose_position"][voxel, orientation].astype(float), rotations)
    assert ok.all()


def test_indices_follow_their_definitions(small_map):
    a = small_map.arrays
    assert np.allclose(a["ri"], a["reachable"].mean(axis=1))
    expected = 0.5 * a["hi"] + 0.3 * a["ri"] + 0.2 * a["mi"]  # HI:RI:MI = 5:3:2, paper Table 2
    assert np.allclose(a["crs"], np.where(a["ri"] > 0, expected, 0.0))
    assert np.all((a["mi"] >= 0) & (a["mi"] <= 1) & (a["hi"] >= 0) & (a["hi"] <= 1))
    assert not np.any(a["harvest_ok"] & ~a["reachable"])


def test_query_is_a_voxel_lookup(small_map):
    a = small_map.arrays
    best = int(np.argmax(a["crs"]))
    scores = small_map.query([a["voxel_centers"][best], [9.0, 9.0, 9.0]])
    assert scores["voxel"][0] == best and scores["voxel"][1] == -1
    assert scores["crs"][0] == pytest.approx(a["crs"][best]) and scores["crs"][1] == 0.0
    assert scores["percentile"][0] == pytest.approx(100.0)
    reachable = a["ri"] > 0
    assert small_map.harvestable(a["voxel_centers"][reachable], 0.0).all()
    assert small_map.harvestable(a["voxel_centers"][reachable], 40.0).mean() == pytest.approx(
        0.6, abs=0.05)


def test_save_load_round_trip_and_json(small_map, map_file):
    loaded = load_map(map_file)
    assert loaded.meta["urdf_sha256"] == small_map.meta["urdf_sha256"]
    assert loaded.meta["roll"] == "free" and loaded.meta["resolution"] == 0.16
    for name in ("reachable", "crs", "pose_quaternion"):
        assert np.array_equal(loaded.arrays[name], small_map.arrays[name])
    exported = small_map.to_json()
    assert len(exported["voxels"]) == int((small_map.ri > 0).sum())
    first = exported["voxels"][0]
    assert {"position", "RI", "MI", "HI", "CRS", "poses"} <= set(first)


def test_map_of_another_urdf_is_refused(map_file, tmp_path):
    other = tmp_path / "other.urdf"
    shutil.copy(rmap_module.URDF_PATH, other)
    other.write_text(other.read_text() + "<!-- changed -->\n")
    with pytest.raises(MapFileError, match="rebuild"):
        load_map(map_file, urdf_path=other)
    with pytest.raises(MapFileError, match="no map file"):
        load_map(tmp_path / "missing.npz")


def test_load_or_build_uses_the_cache(map_file, monkeypatch):
    monkeypatch.setattr(cache, "build_map", lambda *a, **k: pytest.fail("rebuilt"))
    assert load_or_build_map(map_file, config=SMALL).reachable_poses > 0


def test_a_stored_map_fits_only_its_urdf_config_and_code(map_file, tmp_path, monkeypatch):
    assert rmap_module.stored_map_fits(map_file, config=SMALL)
    assert not rmap_module.stored_map_fits(map_file)  # built with another configuration
    assert not rmap_module.stored_map_fits(tmp_path / "missing.npz", config=SMALL)
    other = tmp_path / "other.urdf"
    other.write_text(rmap_module.URDF_PATH.read_text() + "<!-- changed -->\n")
    assert not rmap_module.stored_map_fits(map_file, urdf_path=other, config=SMALL)
    monkeypatch.setattr(rmap_module, "code_sha256", lambda: "0" * 64)
    assert not rmap_module.stored_map_fits(map_file, config=SMALL)


def test_a_map_whose_arrays_are_damaged_is_built_again(map_file, tmp_path, monkeypatch,
                                                        small_map):
    damaged = tmp_path / "damaged.npz"
    with np.load(map_file) as data:
        np.savez(damaged, meta=data["meta"], ri=data["ri"])  # the meta fits, the arrays are gone
    rebuilt = []
    monkeypatch.setattr(cache, "build_map", lambda *a, **k: rebuilt.append(1) or small_map)
    load_or_build_map(damaged, config=SMALL)
    assert rebuilt == [1]


def test_verify_agrees_with_the_oracle(small_map):
    report = verify_map(small_map, samples=150, seed=3, restarts=64)
    assert report["map_solutions_honest"] == report["map_reachable"]
    assert report["precision"] == 1.0
    assert report["recall"] >= 0.95


def test_fixed_roll_reaches_no_more_than_free(small_map):
    fixed = build_map(MapConfig(resolution=0.16, orientations=12, seed_samples=60_000,
                                roll="fixed"))
    assert fixed.meta["roll"] == "fixed"
    assert 0.95 * small_map.reachable_poses <= fixed.reachable_poses <= small_map.reachable_poses


# ---- CLI --------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="orchard")
    add_parsers(parser.add_subparsers(dest="command", required=True))
    return parser


@pytest.mark.parametrize("argv", [
    ["map", "build", "--resolution", "-0.08"],
    ["map", "build", "--orientations", "0"],
    ["map", "build", "--roll", "sideways"],
    ["map", "show", "--index", "xyz"],
    ["map", "query", "--points", "/no/such/points.json"],
    ["map", "verify", "--map", "/no/such/map.npz"],
])
def test_bad_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        _parser().parse_args(argv)
    assert exit_info.value.code == 2
    assert "error" in capsys.readouterr().err


def test_query_prints_a_json_line(map_file, tmp_path, capsys):
    points = tmp_path / "p.json"
    points.write_text(json.dumps({"points": [[0.5, 0.0, 0.3], [5.0, 0.0, 0.0]]}))
    args = _parser().parse_args(["map", "query", "--map", str(map_file), "--points",
                                 str(points), "--json"])
    assert args.handler(args, Console(stderr=True)) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert all(set(p) >= {"ri", "mi", "hi", "crs", "percentile"} for p in result["points"])
    assert result["points"][1]["crs"] == 0.0


def test_bad_input_files_raise_input_error(map_file, tmp_path):
    not_points = tmp_path / "bad.json"
    not_points.write_text('{"points": [[1, 2]]}')
    args = _parser().parse_args(["map", "query", "--map", str(map_file), "--points",
                                 str(not_points)])
    with pytest.raises(InputError):
        args.handler(args, Console(stderr=True))
    args = _parser().parse_args(["map", "show", "--map", str(not_points)])
    with pytest.raises(InputError):
        args.handler(args, Console(stderr=True))


def test_show_writes_a_png(map_file, tmp_path):
    out = tmp_path / "rm.png"
    args = _parser().parse_args(["map", "show", "--map", str(map_file), "--out", str(out),
                                 "--index", "ri"])
    assert args.handler(args, Console(stderr=True)) == 0
    image = cv2.imread(str(out))
    assert image is not None and image.shape[0] >= 400 and image.shape[1] >= 600
    blue, red = image[..., 0].astype(int), image[..., 2].astype(int)
    # the map is drawn red (low) to blue (high): both ends of the colour map are on the page
    assert np.count_nonzero(red - blue > 80) > 200 and np.count_nonzero(blue - red > 80) > 200


def test_a_change_to_the_map_code_rebuilds_the_cached_map(map_file, monkeypatch, small_map):
    rebuilt = []
    monkeypatch.setattr(cache, "build_map", lambda *a, **k: rebuilt.append(1) or small_map)
    # as if indices.py had changed
    monkeypatch.setattr(rmap_module, "code_sha256", lambda: "0" * 64)
    load_or_build_map(map_file, config=SMALL)
    assert rebuilt == [1]
