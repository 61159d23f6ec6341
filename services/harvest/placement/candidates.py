"""Candidate base poses for one fruit (paper 3.5.1-3.5.3): IRM x harvest poses, filtered.

The Husky can only yaw, so of all harvest orientations of the tcp only those that pair with an
IRM entry into a level arm base matter: the entry's own tcp orientation turned about the vertical.
The harvest poses of a fruit are therefore the map's tcp orientations turned by each yaw sample
(the roll about the approach axis is free, so keeping the entry's solved roll loses nothing).
Composing them with the IRM (irm.compose) gives arm-base poses; the filters of 3.5.2 then keep
those that are level (tilt), face the row (yaw limit, approach cone), have the fruit at least
`min_front_m` ahead of the arm base, and, per fruit, the arm base at the mount height and the
Husky footprint clear.

Everything but the fruit's position and height is the same for every fruit, so the composition
is done once at load time, in a "facing frame" (x into the row, origin at the fruit): one table
per fruit-height bin, holding the best entry per cell of the harvesting space (the map's
resolution) and yaw sample. Planning a fruit then only turns the table to the row, moves it to
the fruit and tests the footprint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from description import BASE_LINK_HEIGHT
from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_WIDTH
from schemas.world import World
from services.harvest.arm.kinematics import ArmKinematics
from services.harvest.placement.config import BasePlanConfig
from services.harvest.placement.irm import InverseReachabilityMap, compose
from worldmap.footprint import Footprint
from worldmap.grid import Grid


@dataclass(frozen=True)
class Mount:
    """Where link0 sits on base_link (URDF: a fixed joint, translation only)."""

    xy: np.ndarray  # (2,) link0 origin in base_link
    arm_height: float  # link0 above the ground

    @classmethod
    def from_kinematics(cls, kinematics: ArmKinematics) -> Mount:
        placement = kinematics.base_in_root
        if not np.allclose(placement.rotation, np.eye(3), atol=1e-9):
            raise ValueError("the arm mount must not rotate link0 relative to base_link")
        t = np.asarray(placement.translation, dtype=float)
        return cls(t[:2].copy(), float(t[2] + BASE_LINK_HEIGHT))

    def arm_base(self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """(N, 2) world position of link0 for base_link poses."""
        c, s = np.cos(yaw), np.sin(yaw)
        return np.stack((x + c * self.xy[0] - s * self.xy[1], y + s * self.xy[0] + c * self.xy[1]),
                        axis=1)

    def fruit_in_arm(self, x: np.ndarray, y: np.ndarray, yaw: np.ndarray,
                     fruit: np.ndarray) -> np.ndarray:
        """(N, 3) fruit positions (N, 3) in link0 of base_link poses (the inverse transform)."""
        delta = fruit[:, :2] - self.arm_base(x, y, yaw)
        c, s = np.cos(yaw), np.sin(yaw)
        return np.stack((c * delta[:, 0] + s * delta[:, 1], -s * delta[:, 0] + c * delta[:, 1],
                         fruit[:, 2] - self.arm_height), axis=1)


def yaw_samples(config: BasePlanConfig) -> np.ndarray:
    """Base yaws relative to facing the row, symmetric about 0, within the yaw limit."""
    half = math.floor(config.yaw_limit_deg / config.yaw_step_deg + 1e-9)
    return np.deg2rad(config.yaw_step_deg * np.arange(-half, half + 1))


def rotation_z(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    zero, one = np.zeros_like(c), np.ones_like(c)
    return np.stack((np.stack((c, -s, zero), -1), np.stack((s, c, zero), -1),
                     np.stack((zero, zero, one), -1)), -2)


@dataclass(frozen=True)
class CandidateTables:
    """Per fruit-height bin b, rows starts[b]:starts[b+1]: base_link poses relative to the fruit
    in the facing frame, sorted by cell and then best CRS first."""

    heights: np.ndarray  # (B,) fruit height (world z) of each bin's centre
    bin_m: float
    starts: np.ndarray  # (B + 1,)
    offset: np.ndarray  # (R, 2) base_link position - fruit position, facing frame
    yaw: np.ndarray  # (R,) base yaw relative to facing the row
    yaw_index: np.ndarray  # (R,) its index in yaw_samples
    yaw_count: int
    cell: np.ndarray  # (R,) cell of the harvesting space (unique within a bin)
    entry: np.ndarray  # (R,) IRM row
    crs: np.ndarray  # (R,) the entry's voxel CRS

    def rows_of(self, heights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First row and row count of each fruit height's bin; 0 rows where no IRM entry can
        reach that height."""
        b = np.rint((heights - self.heights[0]) / self.bin_m).astype(np.int64)
        inside = (b >= 0) & (b < len(self.heights))
        b = np.where(inside, b, 0)
        first = self.starts[b]
        return first, np.where(inside, self.starts[b + 1] - first, 0)


def build_tables(irm: InverseReachabilityMap, mount: Mount, config: BasePlanConfig,
                 resolution: float, cone_deg: float, z_tolerance: float) -> CandidateTables:
    rows = np.flatnonzero(irm.harvest_ok & (irm.tcp_position[:, 0] >= config.min_front_m))
    yaws = yaw_samples(config)
    entry, yaw = np.repeat(rows, len(yaws)), np.tile(yaws, len(rows))
    harvest = rotation_z(yaw) @ Rotation.from_quat(irm.tcp_quaternion[entry]).as_matrix()
    facing = harvest[:, 0, 2] >= np.cos(np.deg2rad(cone_deg))
    entry, harvest = entry[facing], harvest[facing]
    position, rotation = compose(np.zeros((len(entry), 3)), harvest, irm, entry)
    # harvest orientations are the entries' own turned about the vertical, so every arm base
    # comes out level by construction; the paper's roll/pitch filter stays as the check of it
    tilt = np.arccos(np.clip(rotation[:, 2, 2], -1.0, 1.0))
    level = tilt <= np.deg2rad(config.tilt_tolerance_deg)
    entry, position, rotation = entry[level], position[level], rotation[level]
    base_yaw = np.arctan2(rotation[:, 1, 0], rotation[:, 0, 0])
    offset = position[:, :2] - np.einsum("nij,j->ni", rotation_z(base_yaw)[:, :2, :2], mount.xy)
    order = np.argsort(position[:, 2])
    entry, base_yaw, offset = entry[order], base_yaw[order], offset[order]
    below = position[order, 2]  # the arm base's height relative to the fruit
    heights = np.arange(mount.arm_height - below[-1],
                        mount.arm_height - below[0] + config.height_bin_m, config.height_bin_m)
    yaw_index = np.rint((base_yaw - yaws[0]) / np.deg2rad(config.yaw_step_deg)).astype(np.int64)
    parts, starts = [], [0]
    for height in heights:
        lo, hi = np.searchsorted(below, [mount.arm_height - height - z_tolerance,
                                         mount.arm_height - height + z_tolerance])
        part = _best_per_cell_and_yaw(np.arange(lo, hi), offset, yaw_index, irm.crs[entry],
                                      resolution, len(yaws))
        parts.append(part)
        starts.append(starts[-1] + len(part[0]))
    picked, cells = (np.concatenate([p[i] for p in parts]) for i in range(2))
    return CandidateTables(heights=heights, bin_m=config.height_bin_m, starts=np.array(starts),
                           offset=offset[picked], yaw=base_yaw[picked],
                           yaw_index=yaw_index[picked], yaw_count=len(yaws), cell=cells,
                           entry=entry[picked], crs=irm.crs[entry[picked]])


def _best_per_cell_and_yaw(rows: np.ndarray, offset: np.ndarray, yaw_index: np.ndarray,
                           crs: np.ndarray, resolution: float,
                           yaw_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Of `rows`, the best CRS per (cell, yaw sample), sorted by cell and then CRS descending.
    Returns (rows, cell ids)."""
    if len(rows) == 0:
        return rows, rows
    ij = np.rint(offset[rows] / resolution).astype(np.int64) + 1000
    cell = ij[:, 0] * 2000 + ij[:, 1]
    key = cell * yaw_count + yaw_index[rows]
    order = np.lexsort((-crs[rows], key))
    first = np.ones(len(order), dtype=bool)
    first[1:] = key[order][1:] != key[order][:-1]
    kept = order[first]
    kept = kept[np.lexsort((-crs[rows][kept], cell[kept]))]
    return rows[kept], cell[kept]


def row_sides(world: World) -> np.ndarray:
    """The two yaws that face the tree row (its normal either way): the row's direction is the
    principal axis of the trunks (x for a single tree)."""
    trunks = np.array([t.trunk.position for t in world.trees], dtype=float)
    direction = np.array([1.0, 0.0])
    if len(trunks) > 1:
        _, _, vt = np.linalg.svd(trunks - trunks.mean(axis=0))
        direction = vt[0]
    along = math.atan2(direction[1], direction[0])
    return np.array([along + math.pi / 2, along - math.pi / 2])


class FootprintTest:
    """Vectorised `Footprint.collides` for the yaws the tables use, exact where it matters.

    Per yaw, one configuration-space grid from a correlation of the occupancy grid with the
    rotated footprint (the grid's own cells, its border occupied): `free` marks cells where no
    footprint centred anywhere in the cell can touch an occupied cell. Every other pose counts
    as colliding (see `clear`); a pose at any other yaw is left to `exact` (navigation's own
    lattice test).
    """

    def __init__(self, grid: Grid, margin: float, yaws: np.ndarray) -> None:
        self.grid = grid
        self.footprint = Footprint(grid, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH, margin)
        self.yaws = wrap_angles(yaws)
        reach = math.ceil(self.footprint.circumradius / grid.resolution) + 2
        occupied = np.pad(grid.occupied, reach, constant_values=True).astype(float)
        self.pad = reach
        self.free = np.array([
            correlate_counts(occupied, _footprint_kernel(self.footprint, grid.resolution,
                                                         reach, yaw)) <= 0.5
            for yaw in self.yaws])  # (yaws, rows, columns)

    def clear(self, x: np.ndarray, y: np.ndarray, k: np.ndarray) -> np.ndarray:
        """(N,) True where the pose at yaws[k] is surely clear. The others count as colliding:
        those not surely colliding pass within a cell or two of an occupied cell, inside the
        margin's reach, and settling each exactly would cost more than the whole plan may take."""
        result = np.zeros(len(x), dtype=bool)
        row, col, inside = self.grid.cell_of(x, y)
        known = inside & (k >= 0)
        result[known] = self.free[k[known], row[known] + self.pad, col[known] + self.pad]
        return result

    def exact(self, x: float, y: float, yaw: float) -> bool:
        """navigation's own verdict: True where the footprint is clear."""
        return not self.footprint.collides(x, y, yaw)

    def blocker(self, x: float, y: float, yaw: float) -> str:
        contact = self.footprint.contact(x, y, yaw)
        return contact.what if contact else "nothing"


@dataclass(frozen=True)
class FruitCandidates:
    """A fruit's surviving base_link poses, one per cell of its harvesting space (the best
    footprint-free entry there), ordered by the estimated total score, best first."""

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    side: np.ndarray  # index into row_sides
    entry: np.ndarray  # IRM row
    crs: np.ndarray  # the entry's CRS (the estimate the KD-tree lookup replaces)
    distance_score: np.ndarray

    def __len__(self) -> int:
        return len(self.x)

    def head(self, count: int) -> FruitCandidates:
        return FruitCandidates(**{k: v[:count] for k, v in self.__dict__.items()})


def fruits_candidates(tables: CandidateTables, sides: np.ndarray, footprint: FootprintTest,
                      config: BasePlanConfig, fruits: np.ndarray,
                      references: np.ndarray) -> list[tuple[FruitCandidates | None, str]]:
    """The candidates of each fruit (world positions (F, 3)), or None and why there are none.
    `references` (F, 2) is where the base is expected to be (the distance score's origin).
    Every fruit's table rows, turned to both sides, go through one set of numpy passes: per
    fruit, its rows for side 0 then side 1, as one fruit at a time would take them."""
    first_row, counts = tables.rows_of(fruits[:, 2])
    n_sides = len(sides)
    segment = np.repeat(counts, n_sides)  # (F * sides,) rows of each (fruit, side)
    owner = np.repeat(np.arange(len(fruits)), counts * n_sides)
    side = np.repeat(np.tile(np.arange(n_sides), len(fruits)), segment)
    within = np.arange(len(owner)) - np.repeat(np.cumsum(segment) - segment, segment)
    row = np.repeat(np.repeat(first_row, n_sides), segment) + within
    c, s = np.cos(sides)[side], np.sin(sides)[side]
    ox, oy = tables.offset[row, 0], tables.offset[row, 1]
    x, y = fruits[owner, 0] + c * ox - s * oy, fruits[owner, 1] + s * ox + c * oy
    free = np.flatnonzero(footprint.clear(x, y, side * tables.yaw_count + tables.yaw_index[row]))
    cell = side[free] * (1 << 40) + tables.cell[row[free]]
    kept = free[_first_of_group(cell, owner[free])]  # rows: by cell, best CRS first
    fruit_of = owner[kept]
    crs = tables.crs[row[kept]]
    distance = np.hypot(x[kept] - references[fruit_of, 0], y[kept] - references[fruit_of, 1])
    score = distance_scores(distance, fruit_of, len(fruits))
    order = np.lexsort((-(config.crs_weight * crs + config.distance_weight * score), fruit_of))
    kept, fruit_of, crs, score = kept[order], fruit_of[order], crs[order], score[order]
    yaw = wrap_angles(sides[side[kept]] + tables.yaw[row[kept]])
    columns = (x[kept], y[kept], yaw, side[kept], tables.entry[row[kept]], crs, score)
    bounds = np.searchsorted(fruit_of, np.arange(len(fruits) + 1))
    starts = np.cumsum(counts * n_sides) - counts * n_sides
    found: list[tuple[FruitCandidates | None, str]] = []
    for f, fruit in enumerate(fruits):
        if counts[f] == 0:
            found.append((None, _height_reason(tables, float(fruit[2]))))
        elif bounds[f] == bounds[f + 1]:
            k = starts[f]
            yaw_k = float(wrap_angles(sides[side[k]] + tables.yaw[row[k]]))
            found.append((None, f"every base pose that reaches it puts the footprint on or next "
                                f"to {footprint.blocker(float(x[k]), float(y[k]), yaw_k)}"))
        else:
            part = slice(bounds[f], bounds[f + 1])
            found.append((FruitCandidates(*(column[part] for column in columns)), ""))
    return found


def _height_reason(tables: CandidateTables, height: float) -> str:
    """Why no table row reaches a fruit at `height`: the edge of the bins it lies beyond
    (rows_of takes heights in [low, high))."""
    low = tables.heights[0] - tables.bin_m / 2
    high = tables.heights[-1] + tables.bin_m / 2
    where = f"at or above {high:.3f}" if height >= high else f"below {low:.3f}"
    return (f"{height:.3f} m high: the map's harvest poses reach fruits from {low:.3f} m to "
            f"under {high:.3f} m high from the mount (arm-base height within the z tolerance); "
            f"this one is {where} m")


def distance_scores(distance: np.ndarray, group: np.ndarray, group_count: int) -> np.ndarray:
    """1 at the nearest candidate of its group, 0 at the farthest (paper 3.5.3, normalised
    min-max over each fruit's filtered set)."""
    lowest = np.full(group_count, np.inf)
    highest = np.full(group_count, -np.inf)
    np.minimum.at(lowest, group, distance)
    np.maximum.at(highest, group, distance)
    low, span = lowest[group], (highest - lowest)[group]
    flat = span <= 1e-12
    return np.where(flat, 1.0, 1.0 - (distance - low) / np.where(flat, 1.0, span))


def _footprint_kernel(footprint: Footprint, resolution: float, reach: int,
                      yaw: float) -> np.ndarray:
    """Cell offsets (rows = y, columns = x) an occupied cell may be at for the footprint at
    `yaw`, centred anywhere in the origin cell, to collide (separating axes of the rotated
    rectangle and the cell grown by the origin cell)."""
    offsets = resolution * np.arange(-reach, reach + 1)
    dx, dy = np.meshgrid(offsets, offsets)
    c, s = math.cos(yaw), math.sin(yaw)
    u, v = dx * c + dy * s, -dx * s + dy * c
    grown = resolution * (abs(c) + abs(s))
    hl, hw = footprint.half_length, footprint.half_width
    near = ((np.abs(u) <= hl + grown) & (np.abs(v) <= hw + grown)
            & (np.abs(dx) <= resolution + hl * abs(c) + hw * abs(s))
            & (np.abs(dy) <= resolution + hl * abs(s) + hw * abs(c)))
    return near.astype(float)


def correlate_counts(image: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """At each cell of `image`, the sum of `kernel` (odd-sized) times the cells it covers
    centred there (zero beyond the border), by FFT: counts, to within 1e-12 or so. numpy's FFT,
    not SciPy's fftconvolve: importing scipy.signal cost the harvest's start 1.3 s."""
    rows, cols = image.shape[0] + kernel.shape[0] - 1, image.shape[1] + kernel.shape[1] - 1
    flipped = kernel[::-1, ::-1]  # a correlation is a convolution with the kernel flipped
    full = np.fft.irfft2(np.fft.rfft2(image, (rows, cols)) * np.fft.rfft2(flipped, (rows, cols)),
                         (rows, cols))
    top, left = (kernel.shape[0] - 1) // 2, (kernel.shape[1] - 1) // 2
    return full[top:top + image.shape[0], left:left + image.shape[1]]


def wrap_angles(angle: np.ndarray) -> np.ndarray:
    """Angles (any shape) in (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(angle, dtype=float)))


def _first_of_group(group: np.ndarray, owner: np.ndarray) -> np.ndarray:
    """Positions of the first element of each run of equal (owner, group) values."""
    first = np.ones(len(group), dtype=bool)
    first[1:] = (group[1:] != group[:-1]) | (owner[1:] != owner[:-1])
    return np.flatnonzero(first)
