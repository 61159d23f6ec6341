"""World files: generated orchards are valid and like the paper's; bad ones name the field."""

from __future__ import annotations

import json
import math

import pytest

from description import ARM_MOUNT_XYZ, BASE_LINK_HEIGHT
from schemas.world import WorldFileError, parse_world
from services.control.cli.main import main as orchard
from services.sim.worldgen import SHOULDER_HEIGHT_IN_LINK0, generate_world


@pytest.mark.parametrize("seed", [0, 11, 12345])
def test_generated_world_is_like_the_papers(seed: int) -> None:
    world = generate_world(seed)
    assert len(world.trees) == 6
    assert 45 <= len(world.fruits) <= 56
    out_of_reach = [f for f in world.fruits if f.placement != "front"]
    assert 0.25 <= len(out_of_reach) / len(world.fruits) <= 0.42
    assert {f.placement for f in out_of_reach} <= {"behind", "high", "deep"}
    for tree in world.trees:
        assert tree.nominal_stop.yaw == pytest.approx(math.pi / 2)
        assert tree.nominal_stop.y < tree.trunk.position[1] - tree.canopy.radii[1]


def test_front_fruits_are_within_reach_of_the_shoulder_and_others_beyond() -> None:
    world = generate_world(5)
    for fruit in world.fruits:
        stop = world.tree(fruit.tree_id).nominal_stop
        shoulder = (stop.x, stop.y + ARM_MOUNT_XYZ[0],
                    BASE_LINK_HEIGHT + ARM_MOUNT_XYZ[2] + SHOULDER_HEIGHT_IN_LINK0)
        reach = math.dist(fruit.position, shoulder)
        assert reach <= 0.80 if fruit.placement == "front" else reach >= 0.98


def test_worlds_differ_by_seed_and_repeat_for_the_same_seed() -> None:
    assert generate_world(3) == generate_world(3)
    a, b = generate_world(3), generate_world(4)
    assert a.trees[1].trunk.position != b.trees[1].trunk.position


def _world_dict() -> dict:
    return json.loads(generate_world(1).model_dump_json())


def test_missing_fruit_position_names_the_field() -> None:
    data = _world_dict()
    del data["fruits"][3]["position"]
    with pytest.raises(WorldFileError, match=r"fruits\.3\.position"):
        parse_world(json.dumps(data))


def test_unknown_tree_and_duplicate_ids_are_named() -> None:
    data = _world_dict()
    data["fruits"][0]["tree_id"] = "tree99"
    with pytest.raises(WorldFileError, match=r"fruits\.0\.tree_id"):
        parse_world(json.dumps(data))
    data = _world_dict()
    data["trees"][2]["id"] = data["trees"][1]["id"]
    with pytest.raises(WorldFileError, match=r"trees\.2\.id: duplicate"):
        parse_world(json.dumps(data))


def test_stop_outside_bounds_is_rejected() -> None:
    data = _world_dict()
    data["trees"][0]["nominal_stop"]["x"] = 1000.0
    with pytest.raises(WorldFileError, match=r"trees\.0\.nominal_stop"):
        parse_world(json.dumps(data))


def test_cli_generate_check_and_bad_file(tmp_path, capsys) -> None:
    good = tmp_path / "w.json"
    assert orchard(["world", "generate", "--seed", "11", "--out", str(good)]) == 0
    assert orchard(["world", "check", str(good)]) == 0
    data = json.loads(good.read_text())
    del data["fruits"][0]["position"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    assert orchard(["world", "check", str(bad)]) == 2
    assert "fruits.0.position" in capsys.readouterr().err
    assert orchard(["world", "check", str(tmp_path / "missing.json")]) == 2
    (tmp_path / "junk.json").write_text("{not json")
    assert orchard(["world", "check", str(tmp_path / "junk.json")]) == 2
