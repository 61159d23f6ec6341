"""What the camera has seen of each tree's canopy, voxel by voxel, from the depth images perception
already takes (an occupancy record in the manner of OctoMap, on a dense grid per tree).

Each depth pixel (every `pixel_stride`-th, both ways) is a ray from the camera: the voxels it
passes through before its return are seen free, the voxel it ends in is seen occupied, each
image voting once per voxel with OctoMap's log-odds (+0.85 a hit, -0.4 a miss, clamped), so a
leaf seen once is not erased by the rays that graze it later. Short of the return, the ray keeps
clear of the surface by two sigma of the depth noise (sigma = k z^2) and half a voxel: noise
must not carve free space into the leaf the ray ended on. A pixel without depth says nothing.
What no ray has reached stays unseen. The grid is a box about the surveyed canopy ellipsoid
(grown by `margin_m`); which voxels are the canopy is kept beside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.canopy import CanopyVoxels, VoxelState, encode_voxels
from schemas.geometry import Vector3
from schemas.world import Tree, load_world

LOG_HIT, LOG_MISS, LOG_MIN, LOG_MAX = 0.85, -0.4, -2.0, 3.5


@dataclass(frozen=True)
class CanopySettings:
    voxel_m: float = 0.05
    margin_m: float = 0.05
    pixel_stride: int = 8
    max_range_m: float = 2.5
    noise_per_m2: float = 0.01


class TreeCanopy:
    """One tree's record: log-odds per voxel, and whether any ray has reached it."""

    def __init__(self, tree: Tree, settings: CanopySettings) -> None:
        self.tree_id, self.voxel_m = tree.id, settings.voxel_m
        centre = np.array(tree.canopy.center, float)
        radii = np.array(tree.canopy.radii, float) + settings.margin_m
        self.shape = tuple(int(n) for n in np.ceil(2 * radii / self.voxel_m))
        self.origin = centre - (np.array(self.shape) - 1) / 2 * self.voxel_m
        axes = [self.origin[i] + self.voxel_m * np.arange(n) for i, n in enumerate(self.shape)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        self.canopy = np.sum(((grid - centre) / radii) ** 2, axis=-1) <= 1.0
        self.log_odds = np.zeros(self.shape, np.float32)
        self.touched = np.zeros(self.shape, bool)
        self.images = 0

    @property
    def lower(self) -> np.ndarray:
        return self.origin - self.voxel_m / 2

    @property
    def upper(self) -> np.ndarray:
        return self.origin + (np.array(self.shape) - 0.5) * self.voxel_m

    def states(self) -> np.ndarray:
        out = np.full(self.shape, VoxelState.UNSEEN, np.uint8)
        out[self.touched] = VoxelState.FREE
        out[self.touched & (self.log_odds > 0)] = VoxelState.OCCUPIED
        return out

    def message(self) -> CanopyVoxels:
        x, y, z = (float(v) for v in self.origin)
        return CanopyVoxels(tree_id=self.tree_id, origin=Vector3(x=x, y=y, z=z),
                            voxel_m=self.voxel_m, shape=self.shape,
                            states=encode_voxels(self.states()),
                            canopy=encode_voxels(self.canopy), images=self.images)

    def integrate(self, camera: np.ndarray, directions: np.ndarray, ranges: np.ndarray,
                  clearance: np.ndarray, max_range_m: float) -> bool:
        """One image's rays: unit `directions` (N, 3) from `camera` (map), each ending in a
        return at `ranges` (N,); one beyond `max_range_m` only says the way there is free. Free
        space stops `clearance` (N,) short of a return. Whether any ray met the box."""
        enter, leave = _slab(camera, directions, self.lower, self.upper)
        reach = np.minimum(ranges, max_range_m)
        meets = (leave > np.maximum(enter, 0.0)) & (enter <= reach)
        if not meets.any():
            return False
        d, r, c = directions[meets], ranges[meets], clearance[meets]
        returned = r <= max_range_m
        start = np.maximum(enter[meets], 0.0)
        stop = np.minimum(leave[meets], np.where(returned, r - c, max_range_m))
        self._vote(self._voxels_along(camera, d, start, stop), LOG_MISS)
        self._vote(self._flat(camera + d[returned] * r[returned, None]), LOG_HIT)
        self.images += 1
        return True

    def _voxels_along(self, camera: np.ndarray, d: np.ndarray, start: np.ndarray,
                      stop: np.ndarray) -> np.ndarray:
        """Flat indices of the voxels the segments [start, stop] along the rays pass, sampled
        every 0.7 voxel (a voxel a ray only clips may be missed: a neighbouring ray sees it)."""
        step = 0.7 * self.voxel_m
        count = np.where(stop > start, np.floor((stop - start) / step).astype(np.int64) + 1, 0)
        ray = np.repeat(np.arange(len(d)), count)
        first = np.cumsum(count) - count
        t = start[ray] + (np.arange(int(count.sum())) - first[ray]) * step
        return self._flat(camera + d[ray] * t[:, None])

    def _flat(self, points: np.ndarray) -> np.ndarray:
        index = np.rint((points - self.origin) / self.voxel_m).astype(np.int64)
        inside = np.all((index >= 0) & (index < np.array(self.shape)), axis=1)
        return np.ravel_multi_index(index[inside].T, self.shape)

    def _vote(self, flat: np.ndarray, amount: float) -> None:
        once = np.zeros(self.log_odds.size, bool)  # a voxel votes once an image: no sort needed
        once[flat] = True
        voxels = np.flatnonzero(once)
        values = self.log_odds.reshape(-1)
        values[voxels] = np.clip(values[voxels] + amount, LOG_MIN, LOG_MAX)
        self.touched.reshape(-1)[voxels] = True


def _slab(origin: np.ndarray, directions: np.ndarray, lower: np.ndarray,
          upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each ray enters and leaves the box (slab method); leave < enter: it misses."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = 1.0 / directions
        near, far = (lower - origin) * inverse, (upper - origin) * inverse
    low, high = np.fmin(near, far), np.fmax(near, far)
    return np.nanmax(low, axis=1), np.nanmin(high, axis=1)


def surveyed_trees(world_path: str | None) -> list[Tree]:
    """The trees of the surveyed world (their canopies bound the record); a world that holds
    fruits is refused: perception must find the fruits, never read them."""
    if world_path is None:
        return []
    world = load_world(world_path)
    if world.fruits:
        raise ValueError(f"{world_path} holds {len(world.fruits)} fruits: perception takes the "
                         "surveyed world (`orchard up` writes it, without the fruits)")
    return world.trees


class CanopyRecords:
    """Every surveyed tree's record; a depth image goes into each tree's box it sees into."""

    def __init__(self, trees: list[Tree], settings: CanopySettings) -> None:
        self.settings, self._surveyed = settings, trees
        self.trees = {t.id: TreeCanopy(t, settings) for t in trees}

    def reset(self) -> None:
        self.trees = {t.id: TreeCanopy(t, self.settings) for t in self._surveyed}

    def integrate(self, depth_m: np.ndarray, ray_xy: np.ndarray,
                  camera_in_map: np.ndarray) -> list[str]:
        """A depth image (optical z, 0: none) with each pixel's ray (x/z, y/z), taken from
        `camera_in_map`; the trees it reached."""
        s = self.settings.pixel_stride
        z, xy = depth_m[::s, ::s].reshape(-1), ray_xy[::s, ::s].reshape(-1, 2)
        has = z > 0
        z, xy = z[has], xy[has]
        optical = np.column_stack((xy, np.ones(len(z))))
        length = np.linalg.norm(optical, axis=1)
        directions = (optical / length[:, None]) @ camera_in_map[:3, :3].T
        ranges = z * length
        clearance = 2 * self.settings.noise_per_m2 * z ** 2 * length + self.settings.voxel_m / 2
        camera = camera_in_map[:3, 3]
        return [tree_id for tree_id, record in self.trees.items()
                if record.integrate(camera, directions, ranges, clearance,
                                    self.settings.max_range_m)]
