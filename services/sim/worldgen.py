"""Generated orchards: one row of six apple trees grown from a seed, and the lanes beside it.

The generator knows trees, not robots. Each tree grows its wood first, then hangs its crop on it:

- **Shapes.** A tall spindle (a leader from the trunk with ten to fifteen near-level laterals in a
  spiral, shorter towards the top) or an open centre (a short trunk with three or four scaffold
  limbs rising outwards, three laterals on each). Trees are 1.9-2.6 m tall; their wood reaches
  0.40-0.55 m across the row and 0.50-0.80 m along it, so with the leaves on it a canopy is about
  1.1-1.45 m wide across the row, as real tall-spindle canopies are (1-1.5 m). Radii are a
  limb's: a leader or scaffold 2.5-4.5 cm, a lateral 1-2.2 cm.
- **Crop.** 40-70 fruits a row (radius 0.03-0.05 m), shared among the trees by the length of
  their fruiting wood, in clusters of one to four as spurs carry them. Spurs grow along the
  laterals and the outer part of the scaffolds, more of them on the canopy's outer, sunlit shell
  and in its lower two thirds. Each fruit hangs on a 1.5-3.5 cm stem below its spur; none touches
  another fruit or any wood.

Trees stand along +x at y = 0, 3-4 m apart. The lane is at negative y and the robot drives it on
a driving line `driving_line_m` from the tree line; beyond the row a narrower lane (`far_lane_m`)
lets it look from the other side. Real tall-spindle rows stand 3-3.5 m apart, which leaves about
2 m between 1-1.5 m canopies. The line, 1.35 m from the tree line, is as near the row as the base
may stand clear of the widest canopy generated: facing the row, its bumper (0.49 m ahead of its
centre) is 0.86 m from the tree line, and 0.76 m with navigation's 0.10 m margin, beyond the
farthest leaf (0.72 m over seeds 0-99), wood and fruit (0.66 m); turning in place there, its
corners (0.57 m from the centre) stay 0.78 m away. Each tree's nominal stop is where that line
faces its trunk (yaw = +pi/2): a property of the orchard, not of an arm. What an arm reaches
from there is for the reachability map to find.

Every random choice is drawn from the seed's generator, so a seed gives the same world.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from schemas.footprint import FOOTPRINT_LENGTH
from schemas.geometry import Pose2D
from schemas.world import Bounds, Branch, Canopy, Fruit, Leaf, Obstacle, Tree, Trunk, World

GOLDEN_ANGLE_RAD = math.pi * (3 - math.sqrt(5))  # the spiral of a leader's laterals
CLUSTER_SIZE_P = (0.35, 0.35, 0.2, 0.1)  # one to four fruits a spur, after thinning
# How far a cluster's fruits hang out from under their spur, by the cluster's size: the stems
# splay so that two, three or four fruits of up to 5 cm ring it without touching
CLUSTER_RING_M = ((0.0, 0.015), (0.045, 0.06), (0.052, 0.068), (0.062, 0.078))
FRUIT_WOOD_GAP_M = 0.005
FRUIT_FRUIT_GAP_M = 0.003
LOWEST_FRUIT_M = 0.3  # bottom of a fruit above the ground
SPUR_STEP_M = 0.03  # spacing of the places along the wood a spur may grow
# Where along a branch (a share of its length from its start) spurs begin: a lateral bears
# nearly all along, a scaffold towards its end, a leader not at all.
LATERAL_BEARS_FROM = 0.15
SCAFFOLD_BEARS_FROM = 0.4
BARREN = 1.0
SHADED_DENSITY = 0.1  # spurs by the trunk, against 1.1 on the outer shell
UPPER_THIRD_DENSITY = 0.4  # of the lower two thirds'


@dataclass(frozen=True)
class GeneratorConfig:
    tree_count: int = 6
    spacing_m: tuple[float, float] = (3.0, 4.0)
    fruit_total: tuple[int, int] = (40, 70)
    open_centre_share: float = 0.4  # of the trees; the others are tall spindles
    height_m: tuple[float, float] = (1.9, 2.6)
    wood_across_m: tuple[float, float] = (0.40, 0.55)  # from the trunk, across the row
    wood_along_m: tuple[float, float] = (0.50, 0.80)  # and along it
    crate_count: tuple[int, int] = (1, 3)
    # The base's centre at the near lane's stops and along its drive, from the tree line
    driving_line_m: float = 1.35
    # The lane beyond the row, from the tree line, where the far side's stops are: the base
    # turns in place there inside its padded footprint (2.0 m left no path into tree 6's,
    # seed 11); the near lane keeps its 3.6 m for the crates and the drive.
    far_lane_m: float = 2.6


@dataclass(frozen=True)
class _Grown:
    """A tree's wood before its crop: each branch bears from `bears_from` of its length on."""

    trunk: Trunk
    branches: list[Branch]
    bears_from: list[float]


@dataclass(frozen=True)
class _Wood:
    """A tree's trunk and branches as capsules: (M, 3) ends and (M,) radii, the trunk first."""

    starts: np.ndarray
    ends: np.ndarray
    radii: np.ndarray

    @classmethod
    def of(cls, trunk: Trunk, branches: list[Branch]) -> _Wood:
        foot = np.array([*trunk.position, 0.0])
        starts = np.array([foot, *(b.start for b in branches)], float)
        ends = np.array([foot + _up(trunk.height), *(b.end for b in branches)], float)
        return cls(starts, ends, np.array([trunk.radius, *(b.radius for b in branches)]))

    def clearance(self, centre: np.ndarray) -> np.ndarray:
        """(M,) distance from `centre` to each capsule's surface."""
        axis = self.ends - self.starts
        t = np.clip(np.einsum("ij,ij->i", centre - self.starts, axis)
                    / np.einsum("ij,ij->i", axis, axis), 0.0, 1.0)
        return np.linalg.norm(self.starts + t[:, None] * axis - centre, axis=1) - self.radii


def generate_world(seed: int, config: GeneratorConfig = GeneratorConfig()) -> World:
    rng = np.random.default_rng(seed)
    xs = _tree_positions(rng, config)
    grown = [_grow(rng, config, x) for x in xs]
    crops = _crop_loads(rng, config, grown)
    trees: list[Tree] = []
    fruits: list[Fruit] = []
    for i, (tree, count) in enumerate(zip(grown, crops, strict=True)):
        tree_id = f"tree{i + 1}"
        for index, centre, radius, spur in _hang_crop(rng, tree, int(count)):
            fruits.append(Fruit(id=f"{tree_id}-f{len(fruits) + 1:02d}", tree_id=tree_id,
                                position=centre, radius=radius, branch=index, stem=spur))
        bulk, canopy = _canopy(tree.trunk, tree.branches)
        stop = Pose2D(x=tree.trunk.position[0], y=-config.driving_line_m, yaw=math.pi / 2)
        trees.append(Tree(id=tree_id, trunk=tree.trunk, canopy=canopy, branches=tree.branches,
                          foliage=_foliage(rng, bulk), nominal_stop=stop))
    bounds = Bounds(x_min=xs[0] - 4.5, x_max=xs[-1] + 3.0, y_min=-3.6, y_max=config.far_lane_m)
    return World(
        name=f"orchard-{seed}",
        seed=seed,
        bounds=bounds,
        robot_start=Pose2D(x=xs[0] - 3.0, y=-config.driving_line_m, yaw=0.0),
        trees=trees,
        fruits=fruits,
        obstacles=_posts(xs) + _crates(rng, config, xs),
    )


def _tree_positions(rng: np.random.Generator, config: GeneratorConfig) -> list[float]:
    gaps = rng.uniform(*config.spacing_m, size=config.tree_count - 1)
    return [0.0, *np.cumsum(gaps).round(3).tolist()]


def _grow(rng: np.random.Generator, config: GeneratorConfig, x: float) -> _Grown:
    base = np.array([x, rng.uniform(-0.08, 0.08), 0.0])
    outline = (rng.uniform(*config.wood_along_m), rng.uniform(*config.wood_across_m))
    height = rng.uniform(*config.height_m)
    radius = round(float(rng.uniform(0.06, 0.10)), 3)
    shape = _open_centre if rng.random() < config.open_centre_share else _spindle
    crotch, limbs = shape(rng, base, outline, height)
    trunk = Trunk(position=_r(base[:2]), radius=radius, height=round(crotch, 3))
    return _Grown(trunk, [branch for branch, _ in limbs], [bears for _, bears in limbs])


def _spindle(rng: np.random.Generator, base: np.ndarray, outline: tuple[float, float],
             height: float) -> tuple[float, list[tuple[Branch, float]]]:
    """A leader from the trunk's top to the tree's (bearing nothing), laterals from the leader
    and the trunk."""
    trunk_top = rng.uniform(0.8, 1.0)
    leader = _branch(base + _up(trunk_top), base + _up(height), rng.uniform(0.025, 0.035))
    limbs = [(leader, BARREN)]
    count = int(rng.integers(10, 16))
    lowest = rng.uniform(0.5, 0.65)
    heights = np.linspace(lowest, height - 0.25, count) + rng.uniform(-0.04, 0.04, count)
    azimuth = rng.uniform(0, 2 * math.pi)
    for z in heights:
        azimuth += GOLDEN_ANGLE_RAD + rng.uniform(-0.2, 0.2)
        vigour = 1 - 0.7 * (z - lowest) / (height - lowest)  # shorter towards the top
        span = _outline_radius(outline, azimuth) * vigour * rng.uniform(0.8, 1.0)
        start = base + _up(z)
        end = start + np.array([span * math.cos(azimuth), span * math.sin(azimuth),
                                span * rng.uniform(-0.15, 0.25)])
        limbs.append((_branch(start, end, 0.012 + 0.01 * vigour), LATERAL_BEARS_FROM))
    return trunk_top, limbs


def _open_centre(rng: np.random.Generator, base: np.ndarray, outline: tuple[float, float],
                 height: float) -> tuple[float, list[tuple[Branch, float]]]:
    """Scaffold limbs from a low crotch, rising outwards and bearing towards their ends, and
    laterals along each."""
    crotch = rng.uniform(0.55, 0.75)
    count = int(rng.integers(3, 5))
    first = rng.uniform(0, 2 * math.pi)
    scaffolds, laterals = [], []
    for i in range(count):
        azimuth = first + 2 * math.pi * i / count + rng.uniform(-0.3, 0.3)
        span = _outline_radius(outline, azimuth) * rng.uniform(0.75, 0.95)
        start = base + _up(crotch)
        end = start + np.array([span * math.cos(azimuth), span * math.sin(azimuth),
                                (height - crotch) * rng.uniform(0.8, 0.95)])
        scaffolds.append((_branch(start, end, rng.uniform(0.03, 0.045)), SCAFFOLD_BEARS_FROM))
        laterals += [(_lateral(rng, base, outline, start, end, azimuth), LATERAL_BEARS_FROM)
                     for _ in range(3)]
    return crotch, scaffolds + laterals


def _lateral(rng: np.random.Generator, base: np.ndarray, outline: tuple[float, float],
             start: np.ndarray, end: np.ndarray, azimuth: float) -> Branch:
    """A lateral off a scaffold, turned aside from it and near level, inside the outline."""
    origin = start + (end - start) * rng.uniform(0.3, 0.85)
    turn = azimuth + rng.choice((-1, 1)) * rng.uniform(0.5, 1.1)
    length = rng.uniform(0.25, 0.45)
    tip = origin + length * np.array([math.cos(turn), math.sin(turn), rng.uniform(-0.1, 0.35)])
    offset = tip[:2] - base[:2]
    limit = _outline_radius(outline, math.atan2(offset[1], offset[0]))
    tip[:2] = base[:2] + offset * min(1.0, limit / np.linalg.norm(offset))
    return _branch(origin, tip, rng.uniform(0.01, 0.02))


def _outline_radius(outline: tuple[float, float], azimuth: float) -> float:
    """How far the wood reaches from the trunk towards `azimuth`: an ellipse, long along +x."""
    along, across = outline
    return 1 / math.hypot(math.cos(azimuth) / along, math.sin(azimuth) / across)


def _branch(start: np.ndarray, end: np.ndarray, radius: float) -> Branch:
    return Branch(start=_r(start), end=_r(end), radius=round(float(radius), 3))


def _crop_loads(rng: np.random.Generator, config: GeneratorConfig,
                grown: list[_Grown]) -> np.ndarray:
    """Each tree's share of the row's crop, by the length of its fruiting wood."""
    total = int(rng.integers(config.fruit_total[0], config.fruit_total[1] + 1))
    wood = np.array([sum(_length(b) * (1 - bears) for b, bears in zip(
        tree.branches, tree.bears_from, strict=True)) for tree in grown])
    return rng.multinomial(total, wood / wood.sum())


def _length(branch: Branch) -> float:
    return math.dist(branch.start, branch.end)


Hung = tuple[int, tuple[float, float, float], float, tuple[float, float, float]]


def _hang_crop(rng: np.random.Generator, tree: _Grown, count: int) -> list[Hung]:
    """`count` fruits (branch index, centre, radius, stem's top) in clusters on spurs drawn
    along the fruiting wood; a fruit that would touch wood or another fruit is not hung, and
    another spur is drawn instead."""
    wood = _Wood.of(tree.trunk, tree.branches)
    sites, weights = _spur_sites(tree)
    hung: list[Hung] = []
    for _ in range(50 * count):
        if len(hung) >= count:
            break
        index, point = sites[rng.choice(len(sites), p=weights)]
        size = min(count - len(hung), 1 + int(rng.choice(4, p=CLUSTER_SIZE_P)))
        hung += _cluster(rng, wood, hung, tree.branches[index], index, point, size)
    return hung


def _spur_sites(tree: _Grown) -> tuple[list[tuple[int, np.ndarray]], np.ndarray]:
    """Places along the fruiting wood a spur may grow, and how likely each is: more on the
    outer shell (far from the trunk's axis) and in the lower two thirds of the tree."""
    axis = np.array(tree.trunk.position)
    ends = np.array([p for b in tree.branches for p in (b.start, b.end)], float)
    bottom, top = ends[:, 2].min(), ends[:, 2].max()
    spread = np.linalg.norm(ends[:, :2] - axis, axis=1).max()
    sites, weights = [], []
    for index, (branch, bears) in enumerate(zip(tree.branches, tree.bears_from, strict=True)):
        start, end = np.array(branch.start), np.array(branch.end)
        steps = int(_length(branch) * (1 - bears) / SPUR_STEP_M)
        for t in np.linspace(bears, 1.0, steps):
            point = start + (end - start) * t
            shell = np.linalg.norm(point[:2] - axis) / spread
            lower = 1.0 if (point[2] - bottom) / (top - bottom) <= 2 / 3 else UPPER_THIRD_DENSITY
            sites.append((index, point))
            weights.append((SHADED_DENSITY + shell**3) * lower)
    return sites, np.array(weights) / sum(weights)


def _cluster(rng: np.random.Generator, wood: _Wood, hung: list[Hung], branch: Branch,
             index: int, point: np.ndarray, size: int) -> list[Hung]:
    """Up to `size` fruits on one spur, splayed around it, each on a stem below it."""
    spur = _r(point + _spur_direction(rng, branch) * (branch.radius + rng.uniform(0.01, 0.03)))
    first = rng.uniform(0, 2 * math.pi)
    ring = rng.uniform(*CLUSTER_RING_M[size - 1])
    cluster: list[Hung] = []
    for k in range(size):
        azimuth = first + 2 * math.pi * k / size + rng.uniform(-0.2, 0.2)
        radius = round(float(rng.uniform(0.03, 0.05)), 3)
        drop = rng.uniform(0.015, 0.035) + radius
        centre = _r(np.add(spur, [ring * math.cos(azimuth), ring * math.sin(azimuth), -drop]))
        if _clear(centre, radius, wood, [*hung, *cluster]):
            cluster.append((index, centre, radius, spur))
    return cluster


def _spur_direction(rng: np.random.Generator, branch: Branch) -> np.ndarray:
    """Out of the branch's side, square to it, and turned downwards as a loaded spur bends."""
    axis = _unit(np.subtract(branch.end, branch.start))
    wanted = np.append(rng.normal(size=2), -1.0)
    return _unit(wanted - axis * (wanted @ axis))


def _clear(centre: tuple[float, float, float], radius: float, wood: _Wood,
           hung: list[Hung]) -> bool:
    if centre[2] - radius < LOWEST_FRUIT_M:
        return False
    if np.any(wood.clearance(np.array(centre)) < radius + FRUIT_WOOD_GAP_M):
        return False
    return all(math.dist(centre, other) >= radius + other_radius + FRUIT_FRUIT_GAP_M
               for _, other, other_radius, _ in hung)


def _canopy(trunk: Trunk, branches: list[Branch]) -> tuple[Canopy, Canopy]:
    """The canopy's bulk about the trunk's axis, where the leaves grow (the wood's extent along
    each axis), and the ellipsoid of the same proportions that holds all the wood and the fruit
    hanging on it: the surveyed shape the camera's search reads."""
    points = np.array([p for b in branches for p in (b.start, b.end)], float)
    bottom, top = points[:, 2].min() - 0.15, points[:, 2].max() + 0.05
    centre = np.array([*trunk.position, (bottom + top) / 2])
    half = np.abs(points - centre).max(axis=0) + 0.08
    half[2] = (top - bottom) / 2
    scale = max(1.0, float(np.linalg.norm((points - centre) / half, axis=1).max()))
    return (Canopy(center=_r(centre), radii=_r(half)),
            Canopy(center=_r(centre), radii=_r(half * scale)))


def _foliage(rng: np.random.Generator, canopy: Canopy) -> list[Leaf]:
    leaves = []
    for _ in range(int(rng.integers(18, 30))):
        point = _in_ellipsoid(rng, canopy, rng.uniform(0.3, 0.85))
        leaves.append(Leaf(center=_r(point), radius=round(float(rng.uniform(0.12, 0.2)), 3)))
    return leaves


def _in_ellipsoid(rng: np.random.Generator, canopy: Canopy, depth: float) -> np.ndarray:
    return np.array(canopy.center) + _unit(rng.normal(size=3)) * np.array(canopy.radii) * depth


def _posts(xs: list[float]) -> list[Obstacle]:
    """Trellis posts in the tree line, between trees and at both ends of the row."""
    gaps = [(a + b) / 2 for a, b in itertools.pairwise(xs)]
    places = [xs[0] - 1.5, *gaps, xs[-1] + 1.5]
    return [Obstacle(id=f"post{i + 1}", kind="post", center=(round(x, 3), 0.0, 0.9),
                     size=(0.1, 0.1, 1.8)) for i, x in enumerate(places)]


def _crates(rng: np.random.Generator, config: GeneratorConfig, xs: list[float]) -> list[Obstacle]:
    """Harvest crates at the outer edge of the lane, clear of the straight drive."""
    crates = []
    for i in range(int(rng.integers(config.crate_count[0], config.crate_count[1] + 1))):
        x = rng.uniform(xs[0], xs[-1])
        y = rng.uniform(-3.2, -2.5 - FOOTPRINT_LENGTH / 4)
        crates.append(Obstacle(id=f"crate{i + 1}", kind="crate", center=_r((x, y, 0.2)),
                               size=(0.6, 0.4, 0.4), yaw=round(float(rng.uniform(-0.5, 0.5)), 3)))
    return crates


def _up(z: float) -> np.ndarray:
    return np.array([0.0, 0.0, z])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _r(values) -> tuple:
    return tuple(round(float(v), 3) for v in values)
