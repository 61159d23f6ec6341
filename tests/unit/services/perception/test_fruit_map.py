"""Fusing views: one to one within the gate, weighted by uncertainty, stable ids."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.fruit_map import FruitMap, Observation

BOX = (0.0, 0.0, 10.0, 10.0)


def _seen(x: float, y: float, z: float, sigma: float = 0.01, score: float = 0.9,
          radius: float = 0.04) -> Observation:
    return Observation(np.array([x, y, z]), radius, sigma, score, BOX)


def test_a_fruit_seen_again_keeps_its_id_and_is_averaged_by_weight() -> None:
    fruits = FruitMap(gate_m=0.05)
    (first,) = fruits.add([_seen(1.0, 0.0, 1.0, sigma=0.01, score=0.8)])
    (again,) = fruits.add([_seen(1.02, 0.0, 1.0, sigma=0.02, score=0.5)])
    assert again.id == first.id and again.views == 2
    # weights 1/0.01^2 = 10000 and 1/0.02^2 = 2500
    assert again.position[0] == pytest.approx((1.0 * 10000 + 1.02 * 2500) / 12500)
    assert again.confidence == pytest.approx(1 - 0.2 * 0.5)
    assert len(fruits.fruits) == 1


def test_beyond_the_gate_is_another_fruit_and_matching_is_one_to_one() -> None:
    fruits = FruitMap(gate_m=0.05, merge_share=0.0)
    (a,) = fruits.add([_seen(0.0, 0.0, 1.0)])
    seen = fruits.add([_seen(0.01, 0.0, 1.0), _seen(0.02, 0.0, 1.0), _seen(0.3, 0.0, 1.0)])
    ids = [f.id for f in seen]
    assert ids[0] == a.id  # the nearer of the two takes the known fruit
    assert len(set(ids)) == 3 and len(fruits.fruits) == 3


def test_forget_starts_over_without_reusing_ids() -> None:
    fruits = FruitMap()
    (a,) = fruits.add([_seen(0.0, 0.0, 1.0)])
    fruits.forget()
    (b,) = fruits.add([_seen(0.0, 0.0, 1.0)])
    assert fruits.fruits == [b] and b.id != a.id and b.views == 1


def test_a_fruit_seen_twice_in_one_view_is_one_fruit_with_the_older_id() -> None:
    fruits = FruitMap(gate_m=0.05, merge_share=0.6)
    (a,) = fruits.add([_seen(0.0, 0.0, 1.0)])
    # matched one to one: the second box of the same fruit, 3 cm off, is new until merged
    seen = fruits.add([_seen(0.005, 0.0, 1.0), _seen(0.03, 0.0, 1.0, sigma=0.02, score=0.5)])
    assert [f.id for f in seen] == [a.id] and len(fruits.fruits) == 1
    # weights 10000 (first view), 10000 (its match), 2500 (the merged box)
    assert seen[0].position[0] == pytest.approx((0.0 * 10000 + 0.005 * 10000 + 0.03 * 2500)
                                                / 22500)
    assert seen[0].views == 3 and seen[0].confidence == pytest.approx(1 - 0.1 * 0.1 * 0.5)


def test_fruits_that_touch_stay_two() -> None:
    fruits = FruitMap(gate_m=0.05, merge_share=0.6)
    seen = fruits.add([_seen(0.0, 0.0, 1.0, radius=0.03), _seen(0.06, 0.0, 1.0, radius=0.03)])
    assert len({f.id for f in seen}) == 2 and len(fruits.fruits) == 2
