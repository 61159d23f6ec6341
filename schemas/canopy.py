"""What perception has seen of each tree's canopy: the query, the voxel record it answers with,
and the record's wire codec (zlib'd uint8 states, base64), shared by both ends.

A voxel's state, over a box about the surveyed canopy: unseen (no depth ray has reached it), free
(rays passed through it) or occupied (rays ended in it); a second mask says which voxels are in
the canopy, the volume fruits hang in (the rest of the box still occludes). Built only from depth
images, the camera's poses and the surveyed canopy volume, never the simulator's truth.
"""

from __future__ import annotations

import base64
import binascii
import zlib
from enum import IntEnum

import numpy as np
from pydantic import Field

from schemas.base import Message, Strict
from schemas.geometry import Vector3

MAX_VOXELS = 200_000  # per tree: a 2 m cube at 3.5 cm


class VoxelState(IntEnum):
    UNSEEN = 0
    FREE = 1
    OCCUPIED = 2


class CanopyQuery(Strict):
    tree_id: str | None = Field(default=None, max_length=64,
                                description="One tree's record; None: every tree's")
    reset: bool = Field(default=False, description="Forget what was seen first (a new mission)")


class CanopyVoxels(Strict):
    tree_id: str = Field(max_length=64)
    origin: Vector3 = Field(description="Centre of voxel (0, 0, 0), in map")
    voxel_m: float = Field(gt=0, le=1)
    shape: tuple[int, int, int]
    states: str = Field(description="VoxelState per voxel, C order (x slowest): uint8, zlib, "
                                    "base64")
    canopy: str = Field(description="1 where the voxel is in the canopy, else 0: as states")
    images: int = Field(ge=0, description="Depth images integrated into it")


class CanopyReport(Message):
    trees: list[CanopyVoxels]


class CanopyDecodeError(ValueError):
    """A record whose states are not what its shape says."""


def encode_voxels(states: np.ndarray) -> str:
    return base64.b64encode(zlib.compress(np.ascontiguousarray(states, np.uint8).tobytes(),
                                          level=1)).decode()


def decode_states(voxels: CanopyVoxels) -> tuple[np.ndarray, np.ndarray]:
    """The (nx, ny, nz) VoxelState array of `voxels` and its canopy mask (bool);
    CanopyDecodeError when malformed."""
    states = _decode(voxels.states, voxels.shape, "states")
    if states.max(initial=0) > max(VoxelState):
        raise CanopyDecodeError(f"a state above {max(VoxelState)}")
    canopy = _decode(voxels.canopy, voxels.shape, "canopy")
    if canopy.max(initial=0) > 1:
        raise CanopyDecodeError("the canopy mask holds a value other than 0 and 1")
    return states, canopy.astype(bool)


def _decode(text: str, shape: tuple[int, int, int], name: str) -> np.ndarray:
    if min(shape) < 1 or int(np.prod(shape)) > MAX_VOXELS:
        raise CanopyDecodeError(f"shape {shape}: each side at least 1, at most {MAX_VOXELS} "
                                "voxels in all")
    try:
        # at most one byte more than the shape needs: a bomb never unpacks in full
        raw = zlib.decompressobj().decompress(base64.b64decode(text, validate=True),
                                              int(np.prod(shape)) + 1)
    except (binascii.Error, zlib.error) as exc:
        raise CanopyDecodeError(f"{name} are not zlib'd base64: {exc}") from exc
    values = np.frombuffer(raw, np.uint8)
    if values.size != int(np.prod(shape)):
        raise CanopyDecodeError(f"{values.size} {name} values for shape {shape}")
    return values.reshape(shape)


def voxel_centres(voxels: CanopyVoxels, index: np.ndarray) -> np.ndarray:
    """(N, 3) map positions of voxel indices (N, 3)."""
    origin = np.array([voxels.origin.x, voxels.origin.y, voxels.origin.z])
    return origin + np.asarray(index, float) * voxels.voxel_m
