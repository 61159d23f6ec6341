"""The visibility ceiling on a hand-built tree: a fruit in front of the canopy shows and can be
grasped, one inside a foliage clump shows in no view, one hung far above the arm shows but has
no grasp from any clear base pose."""

from __future__ import annotations

import pytest

from evaluation.visibility import visibility_ceiling
from schemas.world import Fruit
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration


def test_what_shows_and_what_the_arm_reaches_are_counted_apart() -> None:
    world = one_tree_world(fruits=[
        Fruit(id="front", tree_id="tree1", position=(2.2, -0.6, 1.3), radius=0.04),
        Fruit(id="in_leaf", tree_id="tree1", position=(2.3, 0.0, 1.8), radius=0.04),
        Fruit(id="too_high", tree_id="tree1", position=(1.85, -0.65, 1.7), radius=0.05)])
    ceiling = visibility_ceiling(world, offsets_m=(0.0,), backoffs_m=(0.0,))
    assert ceiling.bases == 2 and ceiling.views == 18
    assert ceiling.fruits == 3
    assert ceiling.visible == 2  # the clump's fruit hides from every view
    assert ceiling.reachable == 1  # 1.7 m up, a metre above the shoulder: out of reach
    assert ceiling.per_tree == {"tree1": (2, 1, 3)}
    assert ceiling.visible_ids == ("front", "too_high") and ceiling.reachable_ids == ("front",)
    assert ceiling.as_dict()["reachable_ids"] == ["front"]
