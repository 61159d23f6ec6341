"""The fruits perception believes in, in `map`: each new view's estimates are matched to the
fruits already seen (one to one, nearest first, within a gate) and fused by their uncertainty;
one that matches none is a new fruit with a new id. Two fruits whose spheres would overlap by
much are one fruit seen twice (a fruit split by a leaf into two boxes, an outlying depth) and
are fused into the older id: two real fruits cannot interpenetrate, and a second id would send
the arm to a fruit already in the bin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment


@dataclass(frozen=True)
class Observation:
    position: np.ndarray  # centre in map
    radius_m: float
    sigma_m: float
    score: float
    box: tuple[float, float, float, float]


@dataclass
class TrackedFruit:
    id: str
    position: np.ndarray
    radius_m: float
    weight: float  # sum of 1 / sigma^2 over its views
    miss: float  # prod(1 - score) over its views
    views: int
    box: tuple[float, float, float, float] | None  # in the latest view that saw it
    score: float  # the detector's score there
    seen_in: int  # the view (FruitMap.view counter) that saw it last

    @property
    def confidence(self) -> float:
        return 1.0 - self.miss


class FruitMap:
    def __init__(self, gate_m: float = 0.05, prefix: str = "fruit",
                 merge_share: float = 0.6) -> None:
        self.gate_m, self.prefix, self.merge_share = gate_m, prefix, merge_share
        self.fruits: list[TrackedFruit] = []
        self.view = 0
        self._next_id = 1

    def forget(self) -> None:
        self.fruits = []

    def add(self, observations: list[Observation]) -> list[TrackedFruit]:
        """Fuse one view's observations; returns the fruits this view saw."""
        self.view += 1
        matched = self._match(observations)
        seen = []
        for i, observation in enumerate(observations):
            fruit = matched.get(i)
            seen.append(self._new(observation) if fruit is None else
                        self._fuse(fruit, observation))
        into = self._merge_overlapping()
        return list({id(f): f for f in (into.get(f.id, f) for f in seen)}.values())

    def _merge_overlapping(self) -> dict[str, TrackedFruit]:
        """Fold each fruit whose centre lies closer to an older one's than `merge_share` of
        their radii's sum into that one; the fruits folded, by id, and where they went."""
        kept: list[TrackedFruit] = []
        into: dict[str, TrackedFruit] = {}
        for fruit in self.fruits:  # oldest first
            host = next((k for k in kept if np.linalg.norm(k.position - fruit.position)
                         < self.merge_share * (k.radius_m + fruit.radius_m)), None)
            if host is None:
                kept.append(fruit)
            else:
                _absorb(host, fruit)
                into[fruit.id] = host
        self.fruits = kept
        return into

    def _match(self, observations: list[Observation]) -> dict[int, TrackedFruit]:
        if not observations or not self.fruits:
            return {}
        here = np.array([o.position for o in observations])
        there = np.array([f.position for f in self.fruits])
        cost = np.linalg.norm(here[:, None] - there[None], axis=2)
        rows, cols = linear_sum_assignment(np.where(cost <= self.gate_m, cost, 1e6))
        return {int(r): self.fruits[int(c)] for r, c in zip(rows, cols, strict=True)
                if cost[r, c] <= self.gate_m}

    def _new(self, o: Observation) -> TrackedFruit:
        fruit = TrackedFruit(f"{self.prefix}-{self._next_id:04d}", o.position.copy(), o.radius_m,
                             1.0 / o.sigma_m ** 2, 1.0 - o.score, 1, o.box, o.score, self.view)
        self._next_id += 1
        self.fruits.append(fruit)
        return fruit

    def _fuse(self, fruit: TrackedFruit, o: Observation) -> TrackedFruit:
        w = 1.0 / o.sigma_m ** 2
        total = fruit.weight + w
        fruit.position = (fruit.position * fruit.weight + o.position * w) / total
        fruit.radius_m = (fruit.radius_m * fruit.weight + o.radius_m * w) / total
        fruit.weight, fruit.miss = total, fruit.miss * (1.0 - o.score)
        fruit.views, fruit.box, fruit.score = fruit.views + 1, o.box, o.score
        fruit.seen_in = self.view
        return fruit


def _absorb(host: TrackedFruit, other: TrackedFruit) -> None:
    """`host` becomes the fusion of both, weighted by their certainty."""
    total = host.weight + other.weight
    host.position = (host.position * host.weight + other.position * other.weight) / total
    host.radius_m = (host.radius_m * host.weight + other.radius_m * other.weight) / total
    host.weight, host.miss, host.views = total, host.miss * other.miss, host.views + other.views
    if other.seen_in > host.seen_in:
        host.box, host.score, host.seen_in = other.box, other.score, other.seen_in
