"""The paper's multi-fruit grouping (3.6): clusters of candidate base positions, their overlaps,
and one base pose per overlap.

1. K-Means++ over every fruit's candidate base positions, k = the number of fruits (3.6.1: each
   fruit is one cluster; Figure 25 draws their hulls).
2. Delaunay triangulation of all positions; an edge joins two positions closer than the density
   radius on the same side of the row whose yaws differ by at most two yaw steps (one base pose
   could stand for both). A position lies in an overlap when its Delaunay neighbourhood holds
   candidates of two or more fruits.
3. Overlap positions joined by edges form regions; a region is valid with at least
   `density_min_positions` positions and a convex hull of at least `min_hull_area_m2`.
4. A region's group is the fruit set its positions share most often (at most
   `max_fruits_per_station`, those with most support first); its base position is the best
   scoring position supporting the whole group, its yaw the principal eigenvector of the
   covariance of the yaw quaternions (3.6.3) of the region's positions within the density
   radius of it on its side. Members' yaws can lie 45 deg apart across a region, and a pose
   turned that far cannot reach the fruits it stood for, so each fruit of the group must pass
   the map's reach test at that pose: a fruit that fails leaves the group (free for another
   group or its own pose), and a group left with one fruit is not formed (its failing fruits
   are not offered again in this region). A region yields groups until no position has two
   fruits near it that are neither taken nor spent there.
5. Regions are taken largest first, each fruit once; every fruit left gets its own best pose.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, Delaunay, QhullError

from services.harvest.placement.candidates import wrap_angles
from services.harvest.placement.config import BasePlanConfig
from services.harvest.placement.cover import Proposal

# grasp.ReachTest.reachable: base_link poses (N, 3), the yaws facing the row (N,), fruits (N, 3)
Reachable = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class CandidateCloud:
    """Every fruit's candidates in one set of arrays."""

    xy: np.ndarray  # (N, 2)
    yaw: np.ndarray
    side: np.ndarray
    fruit: np.ndarray  # fruit index of each position
    score: np.ndarray  # estimated total score
    facing: np.ndarray  # yaw that faces the row on the position's side


@dataclass(frozen=True)
class Region:
    points: np.ndarray  # rows of the cloud
    fruits: tuple[int, ...]
    support: np.ndarray  # (len(points), F) bool: which fruits each position's neighbourhood has


@dataclass(frozen=True)
class Grouping:
    cloud: CandidateCloud
    clusters: np.ndarray  # (N,) K-Means label of each position
    regions: list[Region]
    proposals: list[Proposal]


def principal_yaw(yaws: np.ndarray) -> float:
    """Yaw in (-pi, pi] of the principal eigenvector of the covariance of the yaw quaternions
    (3.6.3)."""
    q = np.stack((np.zeros_like(yaws), np.zeros_like(yaws), np.sin(yaws / 2), np.cos(yaws / 2)),
                 axis=1)
    _, vectors = np.linalg.eigh(q.T @ q / len(q))
    principal = vectors[:, -1]
    return float(wrap_angles(2.0 * np.arctan2(principal[2], principal[3])))


def _edges(cloud: CandidateCloud, config: BasePlanConfig) -> tuple[np.ndarray, np.ndarray]:
    """Delaunay edges short enough, same side, similar yaw (both directions listed)."""
    if len(cloud.xy) < 3:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    try:
        triangles = Delaunay(cloud.xy).simplices
    except QhullError:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    a = np.concatenate((triangles[:, 0], triangles[:, 1], triangles[:, 2]))
    b = np.concatenate((triangles[:, 1], triangles[:, 2], triangles[:, 0]))
    keep = (np.hypot(*(cloud.xy[a] - cloud.xy[b]).T) <= config.density_radius_m) \
        & (cloud.side[a] == cloud.side[b]) \
        & (np.abs(wrap_angles(cloud.yaw[a] - cloud.yaw[b]))
           <= 2 * np.deg2rad(config.yaw_step_deg) + 1e-9)
    a, b = a[keep], b[keep]
    return np.concatenate((a, b)), np.concatenate((b, a))


def _neighbour_fruits(cloud: CandidateCloud, a: np.ndarray, b: np.ndarray,
                      fruit_count: int) -> np.ndarray:
    """(N, F) bool: fruit f has a candidate at or next to position i."""
    n = len(cloud.xy)
    rows = np.concatenate((np.arange(n), a))
    cols = np.concatenate((cloud.fruit, cloud.fruit[b]))
    return coo_matrix((np.ones(len(rows), dtype=bool), (rows, cols)),
                      shape=(n, fruit_count)).toarray()


def _hull_area(xy: np.ndarray) -> float:
    try:
        return float(ConvexHull(xy).volume) if len(xy) >= 3 else 0.0
    except QhullError:
        return 0.0


def find_regions(cloud: CandidateCloud, config: BasePlanConfig,
                 fruit_count: int) -> list[Region]:
    a, b = _edges(cloud, config)
    near = _neighbour_fruits(cloud, a, b, fruit_count)
    overlap = near.sum(axis=1) >= 2
    inner = overlap[a] & overlap[b]
    graph = coo_matrix((np.ones(int(inner.sum())), (a[inner], b[inner])),
                       shape=(len(cloud.xy),) * 2)
    _, label = connected_components(graph, directed=False)
    regions = []
    for component in np.unique(label[overlap]):
        points = np.flatnonzero(overlap & (label == component))
        area = _hull_area(cloud.xy[points])
        if len(points) < config.density_min_positions or area < config.min_hull_area_m2:
            continue
        shared = Counter(tuple(np.flatnonzero(near[p])) for p in points).most_common(1)[0][0]
        support = near[points][:, list(shared)].sum(axis=0)
        fruits = tuple(int(shared[i]) for i in np.argsort(-support, kind="stable"))
        regions.append(Region(points, fruits[:config.max_fruits_per_station], near[points]))
    return regions


def group(cloud: CandidateCloud, config: BasePlanConfig, fruit_count: int,
          singles: dict[int, Proposal], reachable: Reachable,
          fruit_positions: np.ndarray) -> Grouping:
    """The paper's grouping; `singles` holds each fruit's own best pose, used for what is left.
    Every fruit of a group passes `reachable` at the group's pose (`fruit_positions`: (F, 3),
    world frame, indexed as the cloud's fruits)."""
    from sklearn.cluster import KMeans  # here: the harvest's start is the fleet's

    clusters = np.zeros(len(cloud.xy), dtype=np.int64)
    k = len(np.unique(cloud.fruit))
    if k >= 2 and len(cloud.xy) > k:
        clusters = KMeans(n_clusters=k, init="k-means++", n_init=1,
                          random_state=config.seed).fit_predict(cloud.xy)
    regions = find_regions(cloud, config, fruit_count)
    regions.sort(key=lambda r: (-len(r.fruits), -len(r.points)))
    taken = np.zeros(fruit_count, dtype=bool)
    proposals = []
    for region in regions:
        spent = taken.copy()  # taken, or unreachable from a pose this region gave them
        while (fruits := _next_group(region, spent, config.max_fruits_per_station)):
            proposal = _region_pose(cloud, region, fruits, config)
            if proposal is None:
                break
            fruit_index = np.array(fruits)
            ok = reachable(np.tile(proposal.base, (len(fruits), 1)),
                           np.full(len(fruits), proposal.facing), fruit_positions[fruit_index])
            if ok.sum() >= 2:
                proposals.append(Proposal(proposal.base, proposal.facing,
                                          tuple(int(f) for f in fruit_index[ok])))
                taken[fruit_index[ok]] = True
                spent[fruit_index[ok]] = True
            else:
                spent[fruit_index[~ok]] = True
    proposals += [p for f, p in sorted(singles.items()) if not taken[f]]
    return Grouping(cloud, clusters, regions, proposals)


def _next_group(region: Region, unavailable: np.ndarray, cap: int) -> tuple[int, ...]:
    """The fruit set (of fruits not `unavailable`) the region's positions share most often, up
    to `cap` fruits, most supported first; () when no position has two such fruits near."""
    open_support = region.support & ~unavailable[None, :]
    rows = np.flatnonzero(open_support.sum(axis=1) >= 2)
    if len(rows) == 0:
        return ()
    shared = Counter(tuple(np.flatnonzero(open_support[r])) for r in rows).most_common(1)[0][0]
    support = open_support[rows][:, list(shared)].sum(axis=0)
    return tuple(int(shared[i]) for i in np.argsort(-support, kind="stable"))[:cap]


def _region_pose(cloud: CandidateCloud, region: Region, fruits: tuple[int, ...],
                 config: BasePlanConfig) -> Proposal | None:
    """Best scoring region position whose neighbourhood holds all `fruits`; the PCA yaw of the
    region's positions within the density radius of it on its side (itself among them)."""
    members = region.points[region.support[:, list(fruits)].all(axis=1)]
    if len(members) == 0:
        return None
    best = members[np.argmax(cloud.score[members])]
    points = region.points
    near = points[(cloud.side[points] == cloud.side[best])
                  & (np.hypot(*(cloud.xy[points] - cloud.xy[best]).T)
                     <= config.density_radius_m)]
    yaw = principal_yaw(cloud.yaw[near])
    return Proposal((float(cloud.xy[best, 0]), float(cloud.xy[best, 1]), yaw),
                    float(cloud.facing[best]), fruits)
