"""Beyond the paper: cover every reachable fruit with as few base poses as possible, then order
them to shorten the drive.

Candidate stations are the fruits' best base poses (their pools); a station covers every fruit
the map says the arm can harvest from it (grasp.ReachTest). Choosing stations is a set cover per
connected part of the station-fruit graph: by default (`cover_capacity` None) uncapped, solved by
an exhaustive search for small parts and scipy's MILP (HiGHS) beyond; with a capacity, at most
that many fruits each, by a MILP that first covers as many fruits as fit. The fruits then go to
the chosen stations by an assignment that maximises their CRS. The drive order is an open tour
from the start: nearest neighbour, then 2-opt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, LinearConstraint, linear_sum_assignment, milp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

MILP_TIME_LIMIT_S = 2.0
SEARCH_MAX_FRUITS = 60  # exhaustive cover search: fruit sets are Python int bit masks
SEARCH_MAX_STATIONS = 4  # beyond this a cover's search tree grows too fast: the MILP decides
SEARCH_MAX_NODES = 20000


@dataclass(frozen=True)
class Proposal:
    """A base_link pose (x, y, yaw), the yaw facing the row on its side, and its fruits."""

    base: tuple[float, float, float]
    facing: float
    fruits: tuple[int, ...]


@dataclass(frozen=True)
class StationPool:
    base: np.ndarray  # (S, 3)
    facing: np.ndarray  # (S,)


def coverage(pool: StationPool, arm_xy: np.ndarray, fruit_positions: np.ndarray,
             reach_radius: float, reachable) -> tuple[np.ndarray, np.ndarray]:
    """(station, fruit) pairs where `reachable(base, facing, fruit)` holds, searched among the
    fruits within reach_radius of each station's arm base."""
    tree = cKDTree(fruit_positions[:, :2])
    near = tree.query_ball_point(arm_xy, reach_radius)
    counts = np.fromiter((len(n) for n in near), dtype=np.int64, count=len(near))
    station = np.repeat(np.arange(len(near)), counts)
    fruit = np.fromiter((f for n in near for f in n), dtype=np.int64, count=int(counts.sum()))
    ok = reachable(pool.base[station], pool.facing[station], fruit_positions[fruit])
    return station[ok], fruit[ok]


def distinct_sets(station: np.ndarray, fruit: np.ndarray, pair_score: np.ndarray,
                  capacity: int | None = None) -> np.ndarray:
    """Pair rows of the stations worth keeping. Of stations covering the same fruit set S, a
    cover needs at most ceil(|S| / capacity) (one when uncapped): those with the best summed
    score, the lowest-numbered on a tie. The others cannot make a cover smaller or larger."""
    if len(station) == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.lexsort((fruit, station))
    ids, starts, lengths = np.unique(station[order], return_index=True, return_counts=True)
    total = np.add.reduceat(pair_score[order], starts)
    fruit_sets = np.full((len(ids), int(lengths.max())), -1, dtype=np.int64)
    fruit_sets[np.repeat(np.arange(len(ids)), lengths),
               np.arange(len(order)) - np.repeat(starts, lengths)] = fruit[order]
    _, same = np.unique(fruit_sets, axis=0, return_inverse=True)
    same = same.ravel()
    ranked = np.lexsort((ids, -total, same))
    new_set = np.ones(len(ranked), dtype=bool)
    new_set[1:] = same[ranked][1:] != same[ranked][:-1]
    rank_in_set = np.arange(len(ranked)) - np.maximum.accumulate(
        np.where(new_set, np.arange(len(ranked)), 0))
    needed = np.ones(len(ranked), dtype=np.int64) if capacity is None else \
        -(-lengths[ranked] // capacity)
    return np.flatnonzero(np.isin(station, ids[ranked[rank_in_set < needed]]))


def solve_cover(station: np.ndarray, fruit: np.ndarray, pair_score: np.ndarray,
                capacity: int | None) -> dict[int, list[int]]:
    """As many fruits as the pairs and the capacity allow, on as few stations as that takes
    (each with <= capacity fruits), then each fruit at the best scoring chosen station with room.
    Returns {station: [fruits]}. Stations that share no fruit never interact, so each connected
    part is solved on its own. capacity None: no limit (a plain set cover, every fruit that any
    pair covers, each at its best chosen station)."""
    rows = distinct_sets(station, fruit, pair_score, capacity)
    station, fruit, pair_score = station[rows], fruit[rows], pair_score[rows]
    if len(station) == 0:
        return {}
    plan: dict[int, list[int]] = {}
    for part in _components(station, fruit):
        chosen = _fewest_stations(station[part], fruit[part], pair_score[part], capacity)
        keep = part[np.isin(station[part], chosen)]
        plan.update(_assign(station[keep], fruit[keep], pair_score[keep], capacity))
    return plan


def _components(station: np.ndarray, fruit: np.ndarray) -> list[np.ndarray]:
    """Pair rows of each connected part of the station-fruit graph."""
    stations, s_index = np.unique(station, return_inverse=True)
    _, f_index = np.unique(fruit, return_inverse=True)
    s_count = len(stations)
    graph = sparse.coo_matrix((np.ones(len(station)), (s_index, s_count + f_index)),
                              shape=(s_count + f_index.max() + 1,) * 2)
    _, label = connected_components(graph, directed=False)
    pair_label = label[s_index]
    return [np.flatnonzero(pair_label == value) for value in np.unique(pair_label)]


def _fewest_stations(station: np.ndarray, fruit: np.ndarray, pair_score: np.ndarray,
                     capacity: int | None) -> np.ndarray:
    """The stations of a minimum (capacitated) cover."""
    stations, s_index = np.unique(station, return_inverse=True)
    fruits, f_index = np.unique(fruit, return_inverse=True)
    s_count = len(stations)
    if len(fruits) == 1:
        return stations[:1]
    if capacity is None or capacity >= len(fruits):
        exact = _small_cover(s_index, f_index, pair_score, s_count, len(fruits))
        if exact is not None:
            return stations[exact]
        return _plain_cover(stations, s_index, f_index, len(fruits))
    return _capacitated_cover(stations, s_index, f_index, len(fruits), capacity)


def _capacitated_cover(stations: np.ndarray, s_index: np.ndarray, f_index: np.ndarray,
                       fruit_count: int, capacity: int) -> np.ndarray:
    """MILP over x per station and y per pair: each fruit on at most one station, a pair only
    on a chosen station, at most `capacity` pairs per station. Covering one more fruit is worth
    more than all stations together, so it covers as many fruits as possible (with a capacity
    not every fruit may fit), then with the fewest stations."""
    s_count, p_count = len(stations), len(s_index)
    pairs = np.arange(p_count)
    variables = s_count + p_count
    assign = sparse.csr_matrix((np.ones(p_count), (f_index, s_count + pairs)),
                               shape=(fruit_count, variables))
    link = sparse.csr_matrix((np.r_[np.ones(p_count), -np.ones(p_count)],
                              (np.r_[pairs, pairs], np.r_[s_count + pairs, s_index])),
                             shape=(p_count, variables))
    room = sparse.csr_matrix((np.r_[np.ones(p_count), -capacity * np.ones(s_count)],
                              (np.r_[s_index, np.arange(s_count)],
                               np.r_[s_count + pairs, np.arange(s_count)])),
                             shape=(s_count, variables))
    cost = np.r_[np.ones(s_count), -(s_count + 1.0) * np.ones(p_count)]
    result = milp(cost, constraints=[LinearConstraint(assign, 0, 1),
                                     LinearConstraint(link, -np.inf, 0),
                                     LinearConstraint(room, -np.inf, 0)],
                  integrality=np.ones(variables), bounds=Bounds(0, 1),
                  options={"time_limit": MILP_TIME_LIMIT_S})
    if result.x is None:
        return np.array(list(greedy_cover(stations[s_index], f_index, np.zeros(p_count),
                                          capacity)))
    return stations[result.x[:s_count] > 0.5]


def _small_cover(s_index: np.ndarray, f_index: np.ndarray, pair_score: np.ndarray,
                 s_count: int, fruit_count: int) -> np.ndarray | None:
    """A minimum plain cover by exhaustive search, for the small parts planning meets (a few
    stations cover them): covers of 1, 2, ... stations are enumerated by branching on the
    uncovered fruit with fewest stations, and of the minimum ones the most robust wins
    (_most_robust). None when the part is too large to search (the MILP decides)."""
    if fruit_count > SEARCH_MAX_FRUITS:
        return None
    masks = [0] * s_count
    for s, f in zip(s_index.tolist(), f_index.tolist(), strict=True):
        masks[s] |= 1 << f
    by_fruit = [np.unique(s_index[f_index == f]).tolist() for f in range(fruit_count)]
    budget = [SEARCH_MAX_NODES]
    for size in range(1, SEARCH_MAX_STATIONS + 1):
        found = _covers((1 << fruit_count) - 1, size, masks, by_fruit, budget)
        if found is None:
            return None
        if found:
            return _most_robust(np.array(found), s_index, f_index, pair_score, s_count,
                                fruit_count)
    return None


def _most_robust(covers: np.ndarray, s_index: np.ndarray, f_index: np.ndarray,
                 pair_score: np.ndarray, s_count: int, fruit_count: int) -> np.ndarray:
    """Of equally small covers (C, size), the one where most fruits have a second chosen
    station to fall back on when a grasp fails, then the highest sum of each fruit's best
    score."""
    score = np.full((s_count, fruit_count), -np.inf)
    score[s_index, f_index] = pair_score
    scores = score[covers]  # (C, size, F)
    spare = (np.isfinite(scores).sum(axis=1) >= 2).sum(axis=1)
    best = np.lexsort((-scores.max(axis=1).sum(axis=1), -spare))[0]
    return covers[best]


def _covers(left: int, size: int, masks: list[int], by_fruit: list[list[int]],
            budget: list[int]) -> list[list[int]] | None:
    """Every choice of `size` stations (as branched, duplicates possible) covering the fruit
    bits of `left`; None when the node budget ran out. Sizes are tried 1, 2, ... in turn and
    the search stops at the first that has covers, so no branch covers `left` with fewer."""
    budget[0] -= 1
    if budget[0] < 0:
        return None
    if size == 1:
        return [[s] for s in range(len(masks)) if masks[s] & left == left]
    fruits = [f for f in range(len(by_fruit)) if left >> f & 1]
    pivot = min(fruits, key=lambda f: len(by_fruit[f]))
    found: list[list[int]] = []
    for s in by_fruit[pivot]:
        rest = left & ~masks[s]
        tail = _covers(rest, size - 1, masks, by_fruit, budget)
        if tail is None:
            return None
        found += [[s, *t] for t in tail]
    return found


def _plain_cover(stations: np.ndarray, s_index: np.ndarray, f_index: np.ndarray,
                 fruit_count: int) -> np.ndarray:
    covers = sparse.csr_matrix((np.ones(len(s_index)), (f_index, s_index)),
                               shape=(fruit_count, len(stations)))
    result = milp(np.ones(len(stations)), constraints=[LinearConstraint(covers, 1, np.inf)],
                  integrality=np.ones(len(stations)), bounds=Bounds(0, 1),
                  options={"time_limit": MILP_TIME_LIMIT_S})
    if result.x is None:
        return np.array(list(greedy_cover(stations[s_index], f_index, np.zeros(len(s_index)),
                                          fruit_count)))
    return stations[result.x > 0.5]


def _assign(station: np.ndarray, fruit: np.ndarray, pair_score: np.ndarray,
            capacity: int | None) -> dict[int, list[int]]:
    """Each fruit to one of the chosen stations, `capacity` slots each, maximising the summed
    score (an assignment problem over station slots)."""
    stations, s_index = np.unique(station, return_inverse=True)
    fruits, f_index = np.unique(fruit, return_inverse=True)
    capacity = capacity or len(fruits)
    cost = np.full((len(fruits), len(stations) * capacity), 1e6)
    for slot in range(capacity):
        cost[f_index, s_index * capacity + slot] = -pair_score
    rows, cols = linear_sum_assignment(cost)
    plan: dict[int, list[int]] = {}
    for r, c in zip(rows, cols, strict=True):
        if cost[r, c] < 1e6:
            plan.setdefault(int(stations[c // capacity]), []).append(int(fruits[r]))
    return plan


def greedy_cover(station: np.ndarray, fruit: np.ndarray, pair_score: np.ndarray,
                 capacity: int) -> dict[int, list[int]]:
    """The classic greedy (ln n of optimal): the station that covers most uncovered fruits."""
    left = set(fruit.tolist())
    plan: dict[int, list[int]] = {}
    while left:
        open_pairs = np.fromiter((f in left for f in fruit), dtype=bool, count=len(fruit))
        gain = np.bincount(station[open_pairs], weights=1.0 + 1e-3 * pair_score[open_pairs])
        best = int(np.argmax(gain))
        rows = np.flatnonzero(open_pairs & (station == best))
        rows = rows[np.argsort(-pair_score[rows])][:capacity]
        plan[best] = [int(f) for f in fruit[rows]]
        left -= set(plan[best])
    return plan


def drive_order(points: np.ndarray, start: np.ndarray) -> np.ndarray:
    """An open tour from `start` through every point: nearest neighbour, then 2-opt."""
    n = len(points)
    if n <= 1:
        return np.arange(n)
    left, order, here = set(range(n)), [], start
    while left:
        nxt = min(left, key=lambda i: float(np.hypot(*(points[i] - here))))
        order.append(nxt)
        left.remove(nxt)
        here = points[nxt]
    return np.array(_two_opt(np.vstack((start, points)), [0, *(i + 1 for i in order)])) - 1


def _two_opt(points: np.ndarray, route: list[int]) -> list[int]:
    """Reverse segments while that shortens the open route; route[0] (the start) stays."""
    def dist(a: int, b: int) -> float:
        return float(np.hypot(*(points[a] - points[b])))

    improved = True
    while improved:
        improved = False
        for i in range(1, len(route) - 1):
            for j in range(i + 1, len(route)):
                after = route[j + 1] if j + 1 < len(route) else None
                before = dist(route[i - 1], route[i]) + (dist(route[j], after) if after is not None
                                                          else 0.0)
                changed = dist(route[i - 1], route[j]) + (dist(route[i], after)
                                                           if after is not None else 0.0)
                if changed < before - 1e-9:
                    route[i:j + 1] = route[i:j + 1][::-1]
                    improved = True
    return route[1:]


def drive_length(points: np.ndarray, start: np.ndarray) -> float:
    """Straight-line length from `start` through `points` in order (not the navigation path)."""
    if len(points) == 0:
        return 0.0
    route = np.vstack((start, points))
    return float(np.sum(np.hypot(*np.diff(route, axis=0).T)))
