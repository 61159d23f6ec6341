"""Where to put the base for a set of fruits: the function the harvest service calls.

    maps = PlanningMaps.load()                     # once: map, IRM, candidate tables (seconds)
    plan = plan_bases(fruits, world, maps)         # per request: milliseconds
    plan.to_json()                                 # stations, unreachable, timing_ms

Per fruit: candidates from the IRM tables (candidates), the best few re-scored by the
inverse transform and a KD-tree match of the tcp pose to the map (paper 3.5.3). Then the chosen
method proposes stations (cover: set cover; grouping: the paper's 3.6), every (station, fruit)
grasp is re-solved and verified (grasp.refine), a fruit whose grasp fails falls back to its own
best pose, and the stations are put in drive order from the start.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from schemas.world import Tree, World
from services.harvest.arm.collision import CollisionChecker
from services.harvest.arm.kinematics import ArmKinematics, arm_kinematics
from services.harvest.placement.candidates import (
    CandidateTables,
    FootprintTest,
    FruitCandidates,
    Mount,
    build_tables,
    fruits_candidates,
    row_sides,
    yaw_samples,
)
from services.harvest.placement.config import BasePlanConfig
from services.harvest.placement.cover import (
    Proposal,
    StationPool,
    coverage,
    drive_length,
    drive_order,
    solve_cover,
)
from services.harvest.placement.fruits_and_stations import BasePlan, FruitTarget, Station
from services.harvest.placement.grasp import ReachTest, refine
from services.harvest.placement.grouping import CandidateCloud, Grouping, group
from services.harvest.placement.irm import InverseReachabilityMap, load_or_build_irm
from services.harvest.reach.cache import load_or_build_map
from services.harvest.reach.map_file import DEFAULT_MAP_PATH, MapFileError, ReachabilityMap
from worldmap.grid import grid_from_world

# A plan checks a few hundred grasps per batch: one thread answers them in a few ms, while each
# call of Pinocchio's thread pool cost ~7 ms of start-up on the shared 2-core machine (measured).
PLAN_COLLISION_THREADS = 1


@dataclass
class PlanningMaps:
    """Everything that depends on the robot and the map but not on the world or the fruits."""

    rmap: ReachabilityMap
    irm: InverseReachabilityMap
    config: BasePlanConfig
    kinematics: ArmKinematics
    checker: CollisionChecker
    mount: Mount
    tables: CandidateTables
    reach: ReachTest
    kd_tree: cKDTree  # over the map's reachable voxel centres
    kd_crs: np.ndarray
    reach_radius: float  # farthest horizontal reach of a harvest pose from the arm axis
    z_tolerance: float
    cone_deg: float

    @classmethod
    def from_map(cls, rmap: ReachabilityMap, map_path: Path | None = None,
                 config: BasePlanConfig | None = None) -> PlanningMaps:
        config = config or BasePlanConfig()
        resolution = _meta_number(rmap, "resolution")
        cone = config.approach_cone_deg or _meta_number(rmap, "config", "harvest_cone_deg")
        irm = load_or_build_irm(rmap, map_path)
        kinematics = arm_kinematics()
        mount = Mount.from_kinematics(kinematics)
        z_tolerance = config.z_tolerance_m or resolution / 2
        reachable = rmap.ri > 0
        harvest = irm.tcp_position[irm.harvest_ok]
        radius = float(np.max(np.hypot(harvest[:, 0], harvest[:, 1]))) if len(harvest) else 0.0
        return cls(rmap=rmap, irm=irm, config=config, kinematics=kinematics,
                   checker=CollisionChecker(threads=PLAN_COLLISION_THREADS), mount=mount,
                   tables=build_tables(irm, mount, config, resolution, cone, z_tolerance),
                   reach=ReachTest.build(rmap, mount, config, cone),
                   kd_tree=cKDTree(rmap.voxel_centers[reachable]), kd_crs=rmap.crs[reachable],
                   reach_radius=radius + resolution, z_tolerance=z_tolerance, cone_deg=cone)

    @classmethod
    def load(cls, map_path: Path | None = None,
             config: BasePlanConfig | None = None) -> PlanningMaps:
        """The map at `map_path` (built and cached when absent), its IRM beside it."""
        path = Path(map_path) if map_path is not None else DEFAULT_MAP_PATH
        return cls.from_map(load_or_build_map(path), path, config)

    def kd_crs_at(self, local: np.ndarray) -> np.ndarray:
        """CRS of the map voxel holding each tcp position (link0); 0 where that voxel is not
        reachable (the inverse transform failed). A point lies in the voxel whose centre is
        within half a voxel in every axis (Chebyshev distance), so the KD-tree query under that
        metric finds its own voxel's centre and never a reachable neighbour's."""
        half = float(self.rmap.meta["resolution"]) / 2 + 1e-9
        distance, index = self.kd_tree.query(local, p=np.inf, distance_upper_bound=half)
        found = np.isfinite(distance)
        return np.where(found, self.kd_crs[np.where(found, index, 0)], 0.0)


def _meta_number(rmap: ReachabilityMap, *keys: str) -> float:
    """A positive number from the map's meta; MapFileError naming it where it is missing."""
    value = rmap.meta
    try:
        for key in keys:
            value = value[key]
        number = float(value)
    except (KeyError, TypeError, ValueError):
        raise MapFileError(f"the map's meta has no number {'.'.join(keys)}: rebuild the map "
                           "with `orchard map build`") from None
    if not math.isfinite(number) or number <= 0:
        raise MapFileError(f"the map's meta {'.'.join(keys)} = {number} is not positive")
    return number


# (base x, y, yaw in the world, fruit centre in the world) -> whether that grasp is possible
GraspCheck = Callable[[tuple[float, float, float], np.ndarray], bool]


@dataclass(frozen=True)
class WorldContext:
    """What depends on the world but not on the fruits: the occupancy grid of navigation, the
    footprint's configuration-space grids at every yaw a candidate can have, the row's sides."""

    world: World
    footprint: FootprintTest
    sides: np.ndarray

    @classmethod
    def build(cls, world: World, maps: PlanningMaps) -> WorldContext:
        grid = grid_from_world(world, maps.config.grid_resolution_m)
        sides = row_sides(world)
        yaws = (sides[:, None] + yaw_samples(maps.config)[None, :]).ravel()
        return cls(world, FootprintTest(grid, maps.config.footprint_margin_m, yaws), sides)


@dataclass
class _Request:
    """One planning call: the fruits, the world's grid and sides, and what was found so far."""

    maps: PlanningMaps
    config: BasePlanConfig
    fruits: list[FruitTarget]
    positions: np.ndarray  # (F, 3)
    footprint: FootprintTest
    sides: np.ndarray
    references: np.ndarray  # (F, 2) distance-score origin per fruit: its tree's nominal stop
    candidates: dict[int, FruitCandidates] = field(default_factory=dict)
    singles: dict[int, Proposal] = field(default_factory=dict)
    reasons: dict[int, str] = field(default_factory=dict)
    fallbacks: dict[int, list[Proposal]] = field(default_factory=dict)  # best first
    kd_seconds: float = 0.0
    grasp_check: GraspCheck | None = None


def plan_bases(fruits: Sequence[FruitTarget], world: World, maps: PlanningMaps,
               config: BasePlanConfig | None = None,
               start: tuple[float, float] | None = None,
               context: WorldContext | None = None, facing: float | None = None,
               grasp_check: GraspCheck | None = None) -> BasePlan:
    """Stations covering `fruits` (world frame); drive order from `start` (default: the world's
    robot_start). `facing` (a yaw): only stations on the side of the row that a base so turned
    faces it from (the lane it is in), scored by distance from each tree's stop on that side;
    None: either side. `grasp_check(base, fruit)`: a further test of each grasp the map's model
    passed (the pick's own, with the trees, which the map does not know); a failing pair goes to
    its fallbacks like any other. `context` (WorldContext.build) is built here when not given.
    `config` may
    change the method, weights and grouping constants; the constants the tables were built
    with (tolerances, yaw samples, footprint margin) stay those of `maps.config`."""
    started = time.perf_counter()
    config = config or maps.config
    context = context or WorldContext.build(world, maps)
    request = _prepare(fruits, world, maps, config, context, facing)
    request.grasp_check = grasp_check
    prepared = time.perf_counter()
    _collect_candidates(request)
    _validate(request)
    candidates_done = time.perf_counter()
    proposals, grouping = _propose(request)
    proposed = time.perf_counter()
    stations = _verify(request, proposals)
    verified = time.perf_counter()
    origin = np.array(start if start is not None else (world.robot_start.x, world.robot_start.y))
    stations, length = _ordered(stations, origin)
    done = time.perf_counter()
    unreachable = [{"id": request.fruits[i].id, "reason": reason}
                   for i, reason in sorted(request.reasons.items())]
    timing = {"total": done - started, "prepare": prepared - started,
              "candidates": candidates_done - prepared, "kd_lookup": request.kd_seconds,
              "propose": proposed - candidates_done, "verify": verified - proposed,
              "order": done - verified}
    return BasePlan(config.method, stations, unreachable, length,
                    {k: v * 1e3 for k, v in timing.items()},
                    {request.fruits[i].id: c for i, c in request.candidates.items()}, grouping)


def _prepare(fruits: Sequence[FruitTarget], world: World, maps: PlanningMaps,
             config: BasePlanConfig, context: WorldContext, facing: float | None) -> _Request:
    positions = np.array([f.position for f in fruits], dtype=float).reshape(-1, 3)
    sides = context.sides
    if facing is not None:
        sides = sides[np.cos(sides - facing) > 0]
    stops = {t.id: _stop_facing(t, facing) for t in world.trees}
    trunks = np.array([t.trunk.position for t in world.trees], dtype=float)
    ids = [t.id for t in world.trees]
    references = np.array([
        stops.get(f.tree_id or "", stops[ids[int(np.argmin(np.hypot(*(trunks - p[:2]).T)))]])
        for f, p in zip(fruits, positions, strict=True)], dtype=float).reshape(-1, 2)
    return _Request(maps, config, list(fruits), positions, context.footprint, sides,
                    references)


def _stop_facing(tree: Tree, facing: float | None) -> tuple[float, float]:
    """The tree's stop on the side `facing` looks from (its nominal one when None)."""
    stop = tree.nominal_stop
    if facing is not None and math.cos(stop.yaw - facing) < 0:
        stop = tree.far_stop
    return stop.x, stop.y


def _collect_candidates(request: _Request) -> None:
    every = fruits_candidates(request.maps.tables, request.sides, request.footprint,
                              request.config, request.positions, request.references)
    for i, (found, reason) in enumerate(every):
        if found is None:
            request.reasons[i] = reason
        else:
            request.candidates[i] = found


def _validate(request: _Request) -> None:
    """Re-score each fruit's best estimates: inverse transform to the tcp pose in link0 and a
    KD-tree match to the map (one batched query for every fruit), then the total score."""
    maps, config = request.maps, request.config
    heads = {i: c.head(config.validated_per_fruit) for i, c in request.candidates.items()}
    if not heads:
        return
    owner = np.concatenate([np.full(len(h), i) for i, h in heads.items()])
    joined = {name: np.concatenate([getattr(h, name) for h in heads.values()])
              for name in ("x", "y", "yaw", "distance_score")}
    local = maps.mount.fruit_in_arm(joined["x"], joined["y"], joined["yaw"],
                                    request.positions[owner])
    kd_started = time.perf_counter()
    crs = maps.kd_crs_at(local)
    request.kd_seconds += time.perf_counter() - kd_started
    total = np.where(crs > 0, config.crs_weight * crs
                     + config.distance_weight * joined["distance_score"], -np.inf)
    offset = 0
    for i, head in heads.items():
        part = total[offset:offset + len(head)]
        best = int(np.argmax(part))
        if np.isfinite(part[best]):
            request.singles[i] = Proposal((float(head.x[best]), float(head.y[best]),
                                           float(head.yaw[best])),
                                          float(request.sides[head.side[best]]), (i,))
        else:
            request.reasons[i] = "no candidate base pose matched a reachable map voxel"
        offset += len(head)


def _propose(request: _Request) -> tuple[list[Proposal], Grouping | None]:
    usable = {i: c for i, c in request.candidates.items() if i in request.singles}
    if request.config.method == "paper":
        grouping = group(_cloud(request, usable), request.config, len(request.fruits),
                         request.singles, request.maps.reach.reachable, request.positions)
        return _footprint_checked(request, grouping.proposals), grouping
    return _cover(request, usable), None


def _footprint_checked(request: _Request, proposals: list[Proposal]) -> list[Proposal]:
    """A group's PCA yaw is none of the tabled ones: navigation's exact footprint test decides,
    and a group that collides falls back to its fruits' own poses."""
    kept = []
    for proposal in proposals:
        if len(proposal.fruits) == 1 or request.footprint.exact(*proposal.base):
            kept.append(proposal)
        else:
            kept += [request.singles[f] for f in proposal.fruits]
    return kept


def _cloud(request: _Request, usable: dict[int, FruitCandidates]) -> CandidateCloud:
    if not usable:
        empty = np.zeros(0)
        return CandidateCloud(np.zeros((0, 2)), empty, empty.astype(int), empty.astype(int),
                              empty, empty)
    w = request.config
    parts = list(usable.items())
    return CandidateCloud(
        xy=np.concatenate([np.stack((c.x, c.y), axis=1) for _, c in parts]),
        yaw=np.concatenate([c.yaw for _, c in parts]),
        side=np.concatenate([c.side for _, c in parts]),
        fruit=np.concatenate([np.full(len(c), i) for i, c in parts]),
        score=np.concatenate([w.crs_weight * c.crs + w.distance_weight * c.distance_score
                              for _, c in parts]),
        facing=np.concatenate([request.sides[c.side] for _, c in parts]))


def _cover(request: _Request, usable: dict[int, FruitCandidates]) -> list[Proposal]:
    maps, config = request.maps, request.config
    if not usable:
        return []
    pool = _pool(request, usable)
    arm = maps.mount.arm_base(pool.base[:, 0], pool.base[:, 1], pool.base[:, 2])
    station, fruit = coverage(pool, arm, request.positions, maps.reach_radius,
                              maps.reach.reachable)
    own = np.isin(fruit, list(usable))
    station, fruit = station[own], fruit[own]
    local = maps.mount.fruit_in_arm(pool.base[station, 0], pool.base[station, 1],
                                    pool.base[station, 2], request.positions[fruit])
    pair_crs = maps.rmap.crs[maps.rmap.grid.index_of(local)]  # inside: reachable() checked
    plan = solve_cover(station, fruit, pair_crs, config.cover_capacity)
    chosen = {s: Proposal(tuple(float(v) for v in pool.base[s]),  # type: ignore[arg-type]
                          float(pool.facing[s]), tuple(sorted(fruits)))
              for s, fruits in plan.items()}
    proposals = list(chosen.values())
    if config.cover_capacity is None:  # a capacity would leave a full station no room
        _add_fallbacks(request, chosen, station, fruit, pair_crs)
    covered = {f for fruits in plan.values() for f in fruits}
    # the map's quick test rounds the yaw to a sample; a fruit it misses keeps its own pose
    return proposals + [request.singles[i] for i in usable if i not in covered]


def _add_fallbacks(request: _Request, chosen: dict[int, Proposal], station: np.ndarray,
                   fruit: np.ndarray, pair_crs: np.ndarray) -> None:
    """For each fruit, the other chosen stations that cover it, best CRS first: where its grasp
    fails at its own station, one of them saves a station of its own."""
    rows = np.flatnonzero(np.isin(station, list(chosen)))
    for r in rows[np.argsort(-pair_crs[rows], kind="stable")]:
        proposal = chosen[int(station[r])]
        if int(fruit[r]) not in proposal.fruits:
            request.fallbacks.setdefault(int(fruit[r]), []).append(proposal)


def _pool(request: _Request, usable: dict[int, FruitCandidates]) -> StationPool:
    """Each fruit's best `pool_per_fruit` candidates and its validated single, one per cell."""
    count = request.config.pool_per_fruit
    singles = [request.singles[i] for i in usable]
    base = np.concatenate([np.array([p.base for p in singles])]
                          + [np.stack((c.x[:count], c.y[:count], c.yaw[:count]), axis=1)
                             for c in usable.values()])
    facing = np.concatenate([np.array([p.facing for p in singles])]
                            + [request.sides[c.side[:count]] for c in usable.values()])
    resolution = float(request.maps.rmap.meta["resolution"])
    key = np.stack((np.rint(base[:, 0] / resolution), np.rint(base[:, 1] / resolution),
                    np.rint(base[:, 2] / np.deg2rad(request.config.yaw_step_deg))), axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.union1d(first, np.arange(len(singles)))  # singles always stay in the pool
    return StationPool(base[first], facing[first])


def _verify(request: _Request, proposals: list[Proposal]) -> list[Station]:
    """Solve every proposed grasp; a fruit that fails goes to the first of its fallbacks that
    works (other chosen stations that cover it, then its own best pose), then to the first of
    its next `rescue_candidates` candidates that works, and fails for good only when they all
    fail. Each round is one batch (rows are independent); the second only for failed fruits."""
    home = {f: p for p in proposals for f in p.fruits}
    options = {f: _fallback_options(request, f, p) for f, p in home.items()}
    solved = _solved(request, [(o, f) for f, opts in options.items() for o in opts])
    assigned = [solved[key] + (f,) for p in proposals for f in p.fruits
                if (key := (p.base, p.facing, f)) in solved]
    failed = []
    for f in sorted(home):
        if (home[f].base, home[f].facing, f) in solved:
            continue
        found = next((solved[k] for o in options[f][1:] if (k := (o.base, o.facing, f)) in solved),
                     None)
        if found is None:
            failed.append(f)
        else:
            assigned.append((*found, f))
    rescues = {f: _rescue_options(request, f, options[f]) for f in failed}
    solved = _solved(request, [(o, f) for f, opts in rescues.items() for o in opts])
    for f in failed:
        found = next((solved[k] for o in rescues[f] if (k := (o.base, o.facing, f)) in solved),
                     None)
        if found is None:
            request.reasons[f] = (
                f"no grasp passed IK, joint limits and collision at its station, "
                f"{len(options[f]) - 1} fallback pose(s) (other chosen stations covering it, its "
                f"own best pose) or its next {len(rescues[f])} candidate base poses")
        else:
            assigned.append((*found, f))
    return _stations(request, assigned)


def _fallback_options(request: _Request, f: int, station: Proposal) -> list[Proposal]:
    """Its station, the other chosen stations that cover it, then its own best pose."""
    single = request.singles.get(f)
    own = [single] if single is not None and single.base != station.base else []
    return [station, *request.fallbacks.get(f, []), *own]


def _rescue_options(request: _Request, f: int, tried: list[Proposal]) -> list[Proposal]:
    """The fruit's best candidates not tried yet, `rescue_candidates` of them, best first."""
    candidates = request.candidates.get(f)
    if candidates is None:
        return []
    seen = {o.base for o in tried}
    rescue = []
    for k in range(len(candidates)):
        base = (float(candidates.x[k]), float(candidates.y[k]), float(candidates.yaw[k]))
        if base not in seen:
            rescue.append(Proposal(base, float(request.sides[candidates.side[k]]), (f,)))
            if len(rescue) == request.config.rescue_candidates:
                break
    return rescue


def _solved(request: _Request, pairs: list[tuple[Proposal, int]]
            ) -> dict[tuple[tuple[float, float, float], float, int], tuple[Proposal, np.ndarray]]:
    """{(base, facing, fruit): (proposal, joints)} of the pairs whose grasp checks out."""
    unique = list(dict.fromkeys(pairs))
    return {(o.base, o.facing, f): (o, q) for o, f, q in _solve_grasps(request, unique)}


def _stations(request: _Request,
              assigned: list[tuple[Proposal, np.ndarray, int]]) -> list[Station]:
    """One station per base pose, its score the mean CRS of its fruits (one KD-tree query)."""
    by_base: dict[tuple[float, float, float], list[tuple[int, np.ndarray]]] = {}
    for proposal, q, f in assigned:
        by_base.setdefault(proposal.base, []).append((f, q))
    if not by_base:
        return []
    base = np.array([b for b, items in by_base.items() for _ in items])
    fruit = [f for items in by_base.values() for f, _ in items]
    local = request.maps.mount.fruit_in_arm(base[:, 0], base[:, 1], base[:, 2],
                                            request.positions[fruit])
    kd_started = time.perf_counter()
    crs = request.maps.kd_crs_at(local)
    request.kd_seconds += time.perf_counter() - kd_started
    stations, offset = [], 0
    for b, items in by_base.items():
        ids = [request.fruits[f].id for f, _ in items]
        stations.append(Station(b, ids, {i: q.tolist() for i, (_, q) in zip(ids, items,
                                                                             strict=True)},
                                float(np.mean(crs[offset:offset + len(items)]))))
        offset += len(items)
    return stations


def _solve_grasps(request: _Request,
                  pairs: list[tuple[Proposal, int]]) -> list[tuple[Proposal, int, np.ndarray]]:
    if not pairs:
        return []
    maps = request.maps
    base = np.array([p.base for p, _ in pairs])
    facing = np.array([p.facing for p, _ in pairs])
    fruit = request.positions[[f for _, f in pairs]]
    q = refine(maps.reach, maps.kinematics, maps.checker, base, facing, fruit)
    check = request.grasp_check
    return [(p, f, q[k]) for k, (p, f) in enumerate(pairs) if np.all(np.isfinite(q[k]))
            and (check is None or check(p.base, request.positions[f]))]


def _ordered(stations: list[Station], origin: np.ndarray) -> tuple[list[Station], float]:
    if not stations:
        return [], 0.0
    points = np.array([s.base[:2] for s in stations])
    order = drive_order(points, origin)
    return [stations[i] for i in order], drive_length(points[order], origin)
