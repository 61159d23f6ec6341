"""The tour (services/control/tour.py): which stops, in which order, the quoting of unknown tree
ids, and how far a pose is from its stop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_MARGIN_M, FOOTPRINT_WIDTH
from schemas.geometry import Pose2D
from services.control.tour import plan_tour, quote_some, stop_errors
from services.sim.worldgen import generate_world
from worldmap.footprint import Footprint
from worldmap.grid import grid_from_world


def test_tour_visits_every_tree_in_order_or_the_ones_asked() -> None:
    world = generate_world(2)
    assert [s.tree_id for s in plan_tour(world)] == [t.id for t in world.trees]
    assert [s.tree_id for s in plan_tour(world, ["tree3", "tree1"])] == ["tree3", "tree1"]
    with pytest.raises(ValueError, match="tree9"):
        plan_tour(world, ["tree9"])


def test_stop_errors_wrap_yaw() -> None:
    target = Pose2D(x=1, y=1, yaw=math.pi - 0.01)
    position, yaw = stop_errors(Pose2D(x=1.03, y=1.04, yaw=-math.pi + 0.01), target)
    assert position == pytest.approx(0.05) and yaw == pytest.approx(math.degrees(0.02))


def test_an_empty_tree_list_is_refused_not_a_tour_of_no_stops() -> None:
    with pytest.raises(ValueError) as caught:
        plan_tour(generate_world(2), [])
    assert str(caught.value) == ("no trees to visit: name at least one tree, or none for every "
                                 "tree")


def test_unknown_tree_ids_are_quoted_a_few_at_most() -> None:
    unknown = [f"no-such-tree-{i}" for i in range(400_000)]  # about 6 MB of ids
    with pytest.raises(ValueError) as caught:
        plan_tour(generate_world(2), ["tree1", *unknown])
    message = str(caught.value)
    assert "no-such-tree-0" in message and "and 399995 more" in message
    assert len(message) < 500


def test_both_sides_come_back_along_the_far_lane_facing_each_tree() -> None:
    world = generate_world(2)
    stops = plan_tour(world, ["tree1", "tree2"], sides="both")
    assert [(s.tree_id, s.side) for s in stops] == [
        ("tree1", "lane"), ("tree2", "lane"), ("tree2", "far"), ("tree1", "far")]
    tree = world.trees[0]
    lane, far = stops[0].target, stops[3].target
    cy = tree.canopy.center[1]
    # the same distance from the canopy's centre, on the other side of it, facing it
    assert far.x == pytest.approx(lane.x)
    assert far.y - cy == pytest.approx(cy - lane.y) and far.y > cy > lane.y
    assert math.cos(far.yaw) == pytest.approx(0.0, abs=1e-9)
    assert math.sin(far.yaw) == pytest.approx(-1.0)


@pytest.mark.parametrize("seed", [1, 2, 3, 11])
def test_every_far_stop_has_room_for_the_padded_base_to_turn(seed: int) -> None:
    """The generated far lane is wide enough for navigation to reach and leave each far stop:
    the padded footprint is free there at every heading it turns through."""
    world = generate_world(seed)
    grid = grid_from_world(world, 0.05)
    padded = Footprint(grid, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH, FOOTPRINT_MARGIN_M)
    for stop in plan_tour(world, sides="both"):
        if stop.side == "far":
            t = stop.target
            blocked = [yaw for yaw in np.linspace(-math.pi, math.pi, 36, endpoint=False)
                       if padded.collides(t.x, t.y, float(yaw))]
            assert not blocked, f"{stop.tree_id}: blocked at yaw {blocked[:3]}"


def test_five_unknown_ids_are_all_quoted_and_a_sixth_is_counted() -> None:
    assert quote_some(["a", "b", "c", "d", "e"]) == "a, b, c, d, e"
    assert quote_some(["a", "b", "c", "d", "e", "f"]) == "a, b, c, d, e and 1 more"
    assert quote_some(["a", "b", "c"], limit=2) == "a, b and 1 more"


def test_a_long_id_is_quoted_to_its_first_64_characters() -> None:
    assert quote_some(["x" * 64]) == "x" * 64
    assert quote_some(["y" * 70]) == "y" * 64 + "... (6 more characters)"
    assert quote_some(["abcdef"], width=3) == "abc... (3 more characters)"


def test_the_unknown_ids_are_named_in_the_order_asked() -> None:
    with pytest.raises(ValueError, match=r"^unknown tree ids: tree9, tree8$"):
        plan_tour(generate_world(2), ["tree1", "tree9", "tree2", "tree8"])


def test_a_lane_tour_stops_at_each_trees_nominal_stop_on_the_lane_side() -> None:
    world = generate_world(2)
    stops = plan_tour(world, ["tree2", "tree1"])
    assert [(s.tree_id, s.target, s.side) for s in stops] == [
        ("tree2", world.trees[1].nominal_stop, "lane"),
        ("tree1", world.trees[0].nominal_stop, "lane")]
    assert plan_tour(world, ["tree1"], sides="lane") == stops[1:]


def test_a_tour_of_both_sides_ends_at_each_trees_far_stop() -> None:
    world = generate_world(2)
    stops = plan_tour(world, ["tree1", "tree2"], sides="both")
    assert [s.target for s in stops] == [world.trees[0].nominal_stop, world.trees[1].nominal_stop,
                                        world.trees[1].far_stop, world.trees[0].far_stop]


def test_stop_errors_are_a_distance_and_an_absolute_yaw() -> None:
    target = Pose2D(x=2.0, y=-1.0, yaw=0.5)
    # a 3-4-5 triangle; yaw 0.3 rad short of the target, reported positive
    position, yaw = stop_errors(Pose2D(x=5.0, y=3.0, yaw=0.2), target)
    assert position == pytest.approx(5.0) and yaw == pytest.approx(math.degrees(0.3))
    position, yaw = stop_errors(Pose2D(x=2.0, y=-1.0, yaw=0.9), target)
    assert position == 0.0 and yaw == pytest.approx(math.degrees(0.4))
