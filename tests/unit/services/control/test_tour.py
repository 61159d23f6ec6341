from __future__ import annotations

import math

import pytest

from schemas.geometry import Pose2D
from services.control.tour import plan_tour, stop_errors
from services.sim.worldgen import generate_world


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
    with pytest.raises(ValueError, match="no trees to visit"):
        plan_tour(generate_world(2), [])


def test_unknown_tree_ids_are_quoted_a_few_at_most() -> None:
    unknown = [f"no-such-tree-{i}" for i in range(400_000)]  # about 6 MB of ids
    with pytest.raises(ValueError) as caught:
        plan_tour(generate_world(2), ["tree1", *unknown])
    message = str(caught.value)
    assert "no-such-tree-0" in message and "and 399995 more" in message
    assert len(message) < 500
