"""The 2D lidar: a fan of rays in the laser frame's xy plane, cast in closed form against the
exact shapes the scene keeps of what the lidar sees (services/sim/scene.py): leaves and fruits
(spheres), trunks and branches (cylinders with flat ends), obstacles (boxes turned about z).

The robot's own links are not among them (as a laser filter would drop their returns), nor the
ground or anything visual only: the same bodies PyBullet's rayTestBatch met with the world's
collision groups as its mask, and the same ranges to Bullet's own tolerance of 1 mm, for a
fraction of the cost (tests/integration/services/sim/test_lidar_caster.py, benchmarks/lidar.py).
A ray that starts inside a shape is stopped at once, at range 0 (so it reads as no return, like
any hit closer than range_min): Bullet did that for some such rays and let others through.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from services.sim.config import LidarConfig
from services.sim.scene import Box, Cylinder, Scene, Sphere

# 1 - cos^2 of the angle between a ray and a cylinder's axis is taken as at least this (an
# angle of 1e-6 rad): along the axis or nearly, the ray's side interval is then far longer than
# any range where the ray is within the radius of the axis, and empty or far off where not.
PARALLEL = 1e-12


@dataclass(frozen=True)
class Scan:
    angles: np.ndarray
    ranges: np.ndarray  # metres; range_max + 1 where nothing was hit

    @property
    def increment(self) -> float:
        return float(self.angles[1] - self.angles[0])


def beam_angles(config: LidarConfig) -> np.ndarray:
    return np.linspace(config.angle_min, config.angle_max, config.beams)


class LidarCaster:
    """The lidar of one scene: `cast` gives the scan from a pose of the laser frame, with the
    fruits where the simulation has them then."""

    def __init__(self, scene: Scene, config: LidarConfig) -> None:
        self.config = config
        self.angles = beam_angles(config)
        self._cos, self._sin = np.cos(self.angles), np.sin(self.angles)
        self._spheres = _Spheres.of(scene.spheres)
        self._cylinders = _Cylinders.of(scene.cylinders)
        self._boxes = _Boxes.of(scene.boxes)
        self._fruit_ids = list(scene.fruit_radii)
        self._fruit_radii = np.array(list(scene.fruit_radii.values()), float)

    def cast(
        self,
        position: np.ndarray,
        quaternion_xyzw: np.ndarray,
        fruit_centres: Mapping[str, np.ndarray] | np.ndarray,
    ) -> Scan:
        """The scan from the laser frame at `position` turned by `quaternion_xyzw` (in the
        world), with the fruits' centres by id or as an array in the scene's fruit order."""
        origin = np.asarray(position, float)
        x_axis, y_axis, z_axis = _axes(quaternion_xyzw)
        rays = x_axis[:, None] * self._cos + y_axis[:, None] * self._sin  # (3, n), unit
        if isinstance(fruit_centres, Mapping):
            fruit_centres = np.array([fruit_centres[i] for i in self._fruit_ids])
        fruits = _Spheres(np.reshape(fruit_centres, (-1, 3)), self._fruit_radii)
        nearest = np.full(len(self.angles), np.inf)
        for shapes in (self._spheres, self._cylinders, self._boxes, fruits):
            # every ray lies in the laser's xy plane: only shapes that cross it can be met
            crossing = shapes.crossing(origin, z_axis)
            if len(crossing):
                np.minimum(nearest, crossing.entry(origin, rays).min(axis=0), out=nearest)
        seen = (nearest >= self.config.range_min) & (nearest <= self.config.range_max)
        return Scan(angles=self.angles, ranges=np.where(seen, nearest, self.config.range_max + 1))


def _axes(quaternion_xyzw: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A frame's x, y and z axes in the world: the columns of its quaternion's rotation matrix."""
    x, y, z, w = np.asarray(quaternion_xyzw, float) / np.linalg.norm(quaternion_xyzw)
    return (
        np.array([1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w)]),
        np.array([2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w)]),
        np.array([2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)]),
    )


# Each kind of shape, as arrays (k shapes): `crossing` keeps those that reach both sides of a
# plane (through `origin`, with unit `normal`) or touch it; `entry` is the distance along each
# of n unit rays (the columns of `rays`, (3, n)) to where it enters each shape, (k, n): 0 where
# it starts inside the shape, inf where it misses it (or the shape is behind).


@dataclass(frozen=True)
class _Spheres:
    centres: np.ndarray  # (k, 3)
    radii: np.ndarray  # (k,)

    @staticmethod
    def of(spheres: list[Sphere]) -> _Spheres:
        return _Spheres(
            np.array([s.centre for s in spheres], float).reshape(-1, 3),
            np.array([s.radius for s in spheres], float),
        )

    def __len__(self) -> int:
        return len(self.radii)

    def crossing(self, origin: np.ndarray, normal: np.ndarray) -> _Spheres:
        keep = np.abs((self.centres - origin) @ normal) <= self.radii
        return _Spheres(self.centres[keep], self.radii[keep])

    def entry(self, origin: np.ndarray, rays: np.ndarray) -> np.ndarray:
        # |offset + t d| = r with offset = origin - centre and |d| = 1:
        # t^2 + 2 b t + c = 0, b = d . offset, c = |offset|^2 - r^2
        offset = origin - self.centres
        b = offset @ rays
        c = (np.einsum("kj,kj->k", offset, offset) - self.radii**2)[:, None]
        discriminant = b * b - c
        root = np.sqrt(np.maximum(discriminant, 0.0))
        return _entered(np.where(discriminant >= 0, -b - root, np.inf), -b + root)


@dataclass(frozen=True)
class _Cylinders:
    starts: np.ndarray  # (k, 3) the centre of one end cap
    axes: np.ndarray  # (k, 3) unit, towards the other's
    lengths: np.ndarray  # (k,)
    radii: np.ndarray  # (k,)

    @staticmethod
    def of(cylinders: list[Cylinder]) -> _Cylinders:
        starts = np.array([c.start for c in cylinders], float).reshape(-1, 3)
        spans = np.array([c.end for c in cylinders], float).reshape(-1, 3) - starts
        lengths = np.linalg.norm(spans, axis=1)
        radii = np.array([c.radius for c in cylinders], float)
        return _Cylinders(starts, spans / lengths[:, None], lengths, radii)

    def __len__(self) -> int:
        return len(self.radii)

    def crossing(self, origin: np.ndarray, normal: np.ndarray) -> _Cylinders:
        # an end cap, a disc across the axis, reaches r * sin(angle of the axis to the normal)
        # to either side of its centre; the whole cylinder spans its two caps'
        across = self.axes @ normal
        rim = self.radii * np.sqrt(np.maximum(0.0, 1.0 - across**2))
        side0 = (self.starts - origin) @ normal
        side1 = side0 + self.lengths * across
        keep = (np.minimum(side0, side1) - rim <= 0) & (np.maximum(side0, side1) + rim >= 0)
        return _Cylinders(self.starts[keep], self.axes[keep], self.lengths[keep], self.radii[keep])

    def entry(self, origin: np.ndarray, rays: np.ndarray) -> np.ndarray:
        # The solid is where two intervals of t overlap: within r of the axis (the side) and
        # between the planes of the two caps. The ray enters where the later of the two starts
        # (on the side, or through a cap when that interval starts later) if that is before
        # the earlier one ends.
        offset = origin - self.starts
        offset_along = np.einsum("kj,kj->k", offset, self.axes)[:, None]  # (k, 1)
        ray_along = self.axes @ rays  # (k, n)
        # the side: |p + t q| <= r for the parts p, q of offset and d across the axis, that is
        # a t^2 + 2 b t + c <= 0 with a = |q|^2, b = p . q, c = |p|^2 - r^2 (from the dot
        # products of the wholes, as |d| = 1)
        a = np.maximum(1.0 - ray_along**2, PARALLEL)
        b = offset @ rays - ray_along * offset_along
        c = (np.einsum("kj,kj->k", offset, offset) - self.radii**2)[:, None] - offset_along**2
        discriminant = b * b - a * c
        root = np.sqrt(np.maximum(discriminant, 0.0))
        side_in = np.where(discriminant >= 0, (-b - root) / a, np.inf)
        side_out = (-b + root) / a
        # between the caps: 0 <= offset_along + t ray_along <= length; a ray along the caps'
        # planes gets +-inf, all of it or none
        with np.errstate(divide="ignore", invalid="ignore"):
            to_start = -offset_along / ray_along
            to_end = (self.lengths[:, None] - offset_along) / ray_along
        return _entered(
            np.maximum(side_in, np.minimum(to_start, to_end)),
            np.minimum(side_out, np.maximum(to_start, to_end)),
        )


@dataclass(frozen=True)
class _Boxes:
    centres: np.ndarray  # (k, 3)
    half_extents: np.ndarray  # (k, 3)
    frames: np.ndarray  # (k, 3, 3) each box's axes in the world, as rows

    @staticmethod
    def of(boxes: list[Box]) -> _Boxes:
        yaws = np.array([b.yaw for b in boxes], float)
        cos, sin, zero, one = np.cos(yaws), np.sin(yaws), np.zeros_like(yaws), np.ones_like(yaws)
        frames = np.stack(
            [
                np.stack([cos, sin, zero], axis=1),
                np.stack([-sin, cos, zero], axis=1),
                np.stack([zero, zero, one], axis=1),
            ],
            axis=1,
        )
        return _Boxes(
            np.array([b.centre for b in boxes], float).reshape(-1, 3),
            np.array([b.half_extents for b in boxes], float).reshape(-1, 3),
            frames,
        )

    def __len__(self) -> int:
        return len(self.centres)

    def crossing(self, origin: np.ndarray, normal: np.ndarray) -> _Boxes:
        # a box reaches the sum over its axes of half extent times |axis . normal| either side
        reach = (self.half_extents * np.abs(self.frames @ normal)).sum(axis=1)
        keep = np.abs((self.centres - origin) @ normal) <= reach
        return _Boxes(self.centres[keep], self.half_extents[keep], self.frames[keep])

    def entry(self, origin: np.ndarray, rays: np.ndarray) -> np.ndarray:
        # The slab method in each box's own frame: the box is where the three intervals of t
        # between its pairs of opposite faces overlap.
        local_origin = np.einsum("kij,kj->ki", self.frames, origin - self.centres)[..., None]
        local_rays = self.frames @ rays  # (k, 3, n)
        half = self.half_extents[..., None]
        with np.errstate(divide="ignore", invalid="ignore"):
            # a ray along a pair of faces gets +-inf for it: all of the ray or none
            to_low = (-half - local_origin) / local_rays
            to_high = (half - local_origin) / local_rays
        return _entered(
            np.minimum(to_low, to_high).max(axis=1), np.maximum(to_low, to_high).min(axis=1)
        )


def _entered(enter: np.ndarray, leave: np.ndarray) -> np.ndarray:
    """Where a ray that is in a shape from `enter` to `leave` (along it) first is in it: at
    `enter`, or at once (0) if it starts inside; inf if that interval is empty or behind it."""
    return np.where((enter <= leave) & (leave >= 0), np.maximum(enter, 0.0), np.inf)
