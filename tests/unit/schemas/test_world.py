"""World files: generated orchards are valid and like the paper's; bad ones name the field."""

from __future__ import annotations

import json
import math

import pytest

from cli.main import main as orchard
from schemas.world import WorldFileError, parse_world
from services.sim.worldgen import generate_world


@pytest.mark.parametrize("seed", [0, 11, 12345])
def test_generated_world_is_a_row_of_six_with_its_stops_on_the_driving_line(seed: int) -> None:
    world = generate_world(seed)
    assert len(world.trees) == 6
    assert 40 <= len(world.fruits) <= 70
    for tree in world.trees:
        assert tree.nominal_stop.yaw == pytest.approx(math.pi / 2)
        assert tree.nominal_stop.x == tree.trunk.position[0]
        assert tree.nominal_stop.y == world.robot_start.y < -1.0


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


def test_a_fruit_on_a_branch_its_tree_lacks_is_named() -> None:
    data = _world_dict()
    fruit = data["fruits"][0]
    fruit["branch"] = len(next(t for t in data["trees"] if t["id"] == fruit["tree_id"])["branches"])
    with pytest.raises(WorldFileError, match=r"fruits\.0\.branch"):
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


# --- what the fleet can run: strict types, limits, geometry (issue 10 item 11)

@pytest.mark.parametrize("seed", range(31))
def test_generated_worlds_pass_every_check(seed: int) -> None:
    world = generate_world(seed)
    assert parse_world(world.model_dump_json(indent=2)) == world


def _rejects(data: dict, field: str, message: str = "") -> str:
    with pytest.raises(WorldFileError) as caught:
        parse_world(json.dumps(data))
    text = str(caught.value)
    assert field in text, text
    assert message in text, text
    return text


@pytest.mark.parametrize(("path", "value", "field"), [
    (("fruits", 0, "radius"), "0.04", "fruits.0.radius"),
    (("trees", 0, "trunk", "radius"), True, "trees.0.trunk.radius"),
    (("robot_start", "x"), "0.1", "robot_start.x"),
    (("trees", 1, "nominal_stop", "yaw"), False, "trees.1.nominal_stop.yaw"),
    (("bounds", "x_min"), True, "bounds.x_min"),
    (("seed",), "1", "seed"),
    (("obstacles", 0, "center", 2), "0.9", "obstacles.0.center.2"),
])
def test_strings_and_booleans_are_not_numbers(path: tuple, value, field: str) -> None:
    data = _world_dict()
    target = data
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    _rejects(data, field)


def test_a_world_of_every_maximum_count_passes_and_one_more_is_refused() -> None:
    from schemas.world import MAX_FRUITS, MAX_OBSTACLES, MAX_TREES

    data = _world_dict()
    fruit = data["fruits"][0]
    data["fruits"] = [{**fruit, "id": f"f{i}"} for i in range(MAX_FRUITS)]
    parse_world(json.dumps(data))
    data["fruits"].append({**fruit, "id": "one-more"})
    _rejects(data, "fruits", f"at most {MAX_FRUITS} items")

    data = _world_dict()
    data["trees"] += [{**data["trees"][0], "id": f"t{i}"} for i in range(MAX_TREES)]
    _rejects(data, "trees", f"at most {MAX_TREES} items")
    data = _world_dict()
    post = data["obstacles"][0]
    data["obstacles"] = [{**post, "id": f"p{i}"} for i in range(MAX_OBSTACLES + 1)]
    _rejects(data, "obstacles", f"at most {MAX_OBSTACLES} items")


def test_more_shapes_than_the_simulator_can_run_are_refused() -> None:
    from schemas.world import MAX_BRANCHES_PER_TREE, MAX_LEAVES_PER_TREE, MAX_SHAPES

    data = _world_dict()
    tree = data["trees"][0]
    tree["branches"] = (tree["branches"] * 20)[:MAX_BRANCHES_PER_TREE]
    tree["foliage"] = (tree["foliage"] * 20)[:MAX_LEAVES_PER_TREE]
    data["trees"] = [{**tree, "id": f"t{i}"} for i in range(12)]  # 12 x 71 bodies
    fruit = {**data["fruits"][0], "tree_id": "t0"}
    data["fruits"] = [{**fruit, "id": f"f{i}"} for i in range(1000)]
    data["obstacles"] = [{**data["obstacles"][0], "id": f"p{i}"} for i in range(200)]
    _rejects(data, "(root)", f"2052 shapes (trunks, branches, foliage, fruits and obstacles): "
                             f"at most {MAX_SHAPES}")
    data["fruits"] = data["fruits"][:948]
    assert parse_world(json.dumps(data)).shape_count() == MAX_SHAPES


def test_a_hundred_thousand_fruits_are_refused_quickly() -> None:
    import time

    data = _world_dict()
    fruit = data["fruits"][0]
    data["fruits"] = [{**fruit, "id": f"f{i}"} for i in range(100_000)]
    started = time.monotonic()
    _rejects(data, "fruits", "at most 1000 items")
    assert time.monotonic() - started < 10  # orchard up used to fail only after 45 s


@pytest.mark.parametrize(("bounds", "message"), [
    ({"x_min": -1e308, "x_max": 1e308}, "less than or equal to 1000"),
    ({"x_min": 0.0, "x_max": 1000.0}, "at most 100 m"),
    ({"x_min": -5.0, "x_max": 95.0, "y_min": -6.0, "y_max": 6.0}, "at most 1000 m^2"),
])
def test_bounds_are_limited_so_the_grid_stays_small(bounds: dict, message: str) -> None:
    data = _world_dict()
    data["bounds"].update(bounds)
    _rejects(data, "bounds", message)


@pytest.mark.parametrize(("path", "value", "field"), [
    (("trees", 0, "trunk", "radius"), 50.0, "trees.0.trunk.radius"),
    (("trees", 0, "trunk", "height"), 50.0, "trees.0.trunk.height"),
    (("trees", 0, "trunk", "radius"), 0.001, "trees.0.trunk.radius"),
    (("fruits", 2, "radius"), 1.0, "fruits.2.radius"),
    (("fruits", 2, "position", 2), 1e308, "fruits.2.position.2"),
    (("trees", 3, "canopy", "radii", 0), 40.0, "trees.3.canopy.radii.0"),
    (("obstacles", 0, "size", 2), 500.0, "obstacles.0.size.2"),
])
def test_sizes_and_coordinates_are_limited(path: tuple, value, field: str) -> None:
    data = _world_dict()
    target = data
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    _rejects(data, field)


@pytest.mark.parametrize(("path", "length", "field"), [
    (("name",), 201, "name"),
    (("name",), 50 * 1024 * 1024, "name"),
    (("trees", 0, "id"), 65, "trees.0.id"),
    (("fruits", 4, "id"), 1_000_000, "fruits.4.id"),
    (("obstacles", 1, "kind"), 65, "obstacles.1.kind"),
])
def test_names_and_ids_have_a_length_limit(path: tuple, length: int, field: str) -> None:
    data = _world_dict()
    target = data
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = "x" * length
    text = _rejects(data, field, "at most")
    assert len(text) < 2000  # the message does not quote the value


@pytest.mark.parametrize("bad_id", ["tree\n1", "tree,1", " tree1", "tree\x1b[31m"])
def test_ids_cannot_forge_log_lines_or_break_the_trees_option(bad_id: str) -> None:
    data = _world_dict()
    data["trees"][0]["id"] = bad_id
    for fruit in data["fruits"]:
        if fruit["tree_id"] == "tree1":
            fruit["tree_id"] = bad_id
    _rejects(data, "trees.0.id")


def test_a_nominal_stop_inside_a_trunk_is_refused() -> None:
    data = _world_dict()
    x, y = data["trees"][2]["trunk"]["position"]
    data["trees"][2]["nominal_stop"].update(x=x, y=y)
    _rejects(data, "trees.2.nominal_stop", "overlaps the trunk of tree 'tree3'")


def test_a_nominal_stop_whose_footprint_touches_a_trunk_is_refused() -> None:
    from schemas.footprint import FOOTPRINT_LENGTH

    data = _world_dict()
    tree = data["trees"][0]
    x, y = tree["trunk"]["position"]
    radius = tree["trunk"]["radius"]
    # facing the trunk (yaw pi/2), the front edge 5 cm from the bark: inside the 10 cm clearance
    tree["nominal_stop"].update(x=x, y=y - radius - FOOTPRINT_LENGTH / 2 - 0.05)
    _rejects(data, "trees.0.nominal_stop", "with 0.10 m clearance overlaps the trunk")


def test_the_start_inside_a_trunk_or_an_obstacle_is_refused() -> None:
    data = _world_dict()
    x, y = data["trees"][0]["trunk"]["position"]
    data["robot_start"].update(x=x, y=y)
    _rejects(data, "robot_start", "overlaps the trunk of tree 'tree1'")
    data = _world_dict()
    crate = next(o for o in data["obstacles"] if o["kind"] == "crate")
    data["robot_start"].update(x=crate["center"][0], y=crate["center"][1] + 0.5)
    _rejects(data, "robot_start", f"overlaps obstacle {crate['id']!r}")


def test_a_footprint_reaching_past_the_bounds_is_refused() -> None:
    data = _world_dict()
    data["robot_start"].update(x=data["bounds"]["x_min"] + 0.2, yaw=0.0)
    _rejects(data, "robot_start", "reaches outside bounds")


def test_a_trunk_outside_the_bounds_is_refused() -> None:
    data = _world_dict()
    data["trees"][5]["trunk"]["position"][1] = 50.0
    _rejects(data, "trees.5.trunk.position", "outside bounds")


def test_the_footprint_checks_are_exact_where_shapes_just_miss() -> None:
    from schemas.footprint import FOOTPRINT_WIDTH
    from schemas.world import STOP_CLEARANCE_M

    data = _world_dict()
    post = data["obstacles"][1]
    px, py = post["center"][:2]
    half_post = post["size"][0] / 2
    # beside the post, broadside (yaw 0: the footprint's half width along y)
    gap = FOOTPRINT_WIDTH / 2 + STOP_CLEARANCE_M + half_post
    data["trees"][0]["nominal_stop"].update(x=px, y=py - gap - 0.002, yaw=0.0)
    parse_world(json.dumps(data))
    data["trees"][0]["nominal_stop"].update(y=py - gap + 0.002)
    _rejects(data, "trees.0.nominal_stop", f"overlaps obstacle {post['id']!r}")


# --- files that are not text (issue 10 item 10)

@pytest.mark.parametrize("content", [
    bytes(range(256)),
    json.dumps({"name": "utf-16"}).encode("utf-16"),
    b'{"name": "\xe9t\xe9"}',  # latin-1
])
def test_a_binary_or_non_utf8_world_file_is_a_world_file_error(tmp_path, capsys,
                                                                content: bytes) -> None:
    from schemas.world import load_world

    path = tmp_path / "w.json"
    path.write_bytes(content)
    with pytest.raises(WorldFileError, match="not a UTF-8 text file"):
        load_world(path)
    assert orchard(["world", "check", str(path)]) == 2
    assert "not a UTF-8 text file" in " ".join(capsys.readouterr().err.split())  # rich wraps


def test_a_world_file_larger_than_the_limit_is_refused_unread(tmp_path) -> None:
    from schemas.world import MAX_WORLD_FILE_BYTES, load_world

    path = tmp_path / "w.json"
    with path.open("wb") as stream:
        stream.truncate(MAX_WORLD_FILE_BYTES + 1)
    with pytest.raises(WorldFileError, match="larger than 16 MiB"):
        load_world(path)


def test_a_directory_is_not_a_world_file(tmp_path) -> None:
    from schemas.world import load_world

    with pytest.raises(WorldFileError, match="cannot read"):
        load_world(tmp_path)


def test_a_long_list_of_errors_is_cut_short() -> None:
    data = _world_dict()
    for fruit in data["fruits"]:
        fruit["radius"] = "big"
    text = _rejects(data, "fruits.0.radius")
    assert "fruits.19.radius" in text and "fruits.20.radius" not in text
    assert f"and {len(data['fruits']) - 20} more" in text
