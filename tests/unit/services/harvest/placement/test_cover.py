"""The set cover against exhaustive search on small random instances, capped and uncapped."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from services.harvest.placement.cover import solve_cover

ISSUE_PAIRS = [(0, 0), (0, 2), (0, 3), (0, 4), (1, 0), (1, 4), (2, 2), (2, 3), (3, 1), (3, 2),
               (4, 1), (4, 2)]  # (fruit, station)


def exhaustive_best(fruit: np.ndarray, station: np.ndarray,
                    capacity: int | None) -> tuple[int, int]:
    """(most fruits placed, fewest stations for that) over every way of giving each fruit one
    of its stations or none, within the capacity."""
    options = {int(f): [None, *sorted(set(station[fruit == f].tolist()))] for f in set(fruit)}
    best = (0, 0)
    for choice in itertools.product(*options.values()):
        used = [s for s in choice if s is not None]
        if capacity is not None and any(used.count(s) > capacity for s in set(used)):
            continue
        best = max(best, (len(used), -len(set(used))))
    return best[0], -best[1]


def check(plan: dict[int, list[int]], fruit: np.ndarray, station: np.ndarray,
          capacity: int | None) -> tuple[int, int]:
    pairs = set(zip(fruit.tolist(), station.tolist(), strict=True))
    placed = [f for fruits in plan.values() for f in fruits]
    assert len(placed) == len(set(placed)), "a fruit placed twice"
    for s, fruits in plan.items():
        assert fruits, "a station with no fruit"
        assert capacity is None or len(fruits) <= capacity
        assert all((f, s) in pairs for f in fruits), "a fruit at a station that cannot reach it"
    return len(placed), len(plan)


def instance(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    fruits, stations = rng.integers(1, 6), rng.integers(1, 6)
    covers = rng.random((fruits, stations)) < rng.uniform(0.2, 0.7)
    fruit, station = np.nonzero(covers)
    return fruit, station, rng.random(len(fruit))


def test_the_issues_instance_places_every_fruit_with_capacity_one() -> None:
    fruit, station = (np.array(x) for x in zip(*ISSUE_PAIRS, strict=True))
    plan = solve_cover(station, fruit, np.ones(len(fruit)), capacity=1)
    assert check(plan, fruit, station, 1) == (5, 5)


@pytest.mark.parametrize("capacity", [None, 1, 2, 3])
def test_matches_exhaustive_search_on_random_instances(capacity: int | None) -> None:
    rng = np.random.default_rng(100 + (capacity or 0))
    tried = 0
    while tried < 100:
        fruit, station, score = instance(rng)
        if len(fruit) == 0:
            continue
        tried += 1
        got = check(solve_cover(station, fruit, score, capacity), fruit, station, capacity)
        assert got == exhaustive_best(fruit, station, capacity), (fruit, station)
