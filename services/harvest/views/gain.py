"""How much of a tree's unseen canopy a camera pose would reveal (occlusion-aware volumetric
gain, as in next-best-view planning).

Each unseen canopy voxel in the pose's frustum and range counts by the chance that the line of
sight to it is clear: an occupied voxel on the way blocks it, a free one does not, and an unseen
one lets it through with probability 1 - `unseen_opacity` per voxel of path (it may be a leaf).
Of several views, a voxel counts by the chance at least one sees it, so views that reveal the
same voxels do not add up; the greedy choice of views stops when the next adds less than a
threshold (greedy is within 1 - 1/e of the best set for such coverage gains).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.canopy import CanopyVoxels, VoxelState, decode_states, voxel_centres


@dataclass(frozen=True)
class Lens:
    """The camera as planned with: the D435i's nominal pinhole and the range perception uses."""

    width: int = 640
    height: int = 480
    fx: float = 610.0
    fy: float = 610.0
    cx: float = 320.0
    cy: float = 240.0
    min_range_m: float = 0.1
    max_range_m: float = 2.5


@dataclass(frozen=True)
class Record:
    """A decoded canopy record, and its unseen canopy voxels (the targets)."""

    origin: np.ndarray
    voxel_m: float
    states: np.ndarray  # (nx, ny, nz) VoxelState
    targets: np.ndarray  # (U, 3) centres of the unseen canopy voxels, in map

    @classmethod
    def of(cls, message: CanopyVoxels) -> Record:
        states, canopy = decode_states(message)
        index = np.argwhere((states == VoxelState.UNSEEN) & canopy)
        return cls(np.array([message.origin.x, message.origin.y, message.origin.z]),
                   message.voxel_m, states, voxel_centres(message, index))

    def state_at(self, points: np.ndarray) -> np.ndarray:
        """The state of the voxel at each point; FREE outside the record's box."""
        index = np.rint((points - self.origin) / self.voxel_m).astype(np.int64)
        inside = np.all((index >= 0) & (index < np.array(self.states.shape)), axis=-1)
        out = np.full(points.shape[:-1], VoxelState.FREE, np.uint8)
        out[inside] = self.states[tuple(index[inside].T)]
        return out


def visibility(record: Record, camera_in_map: np.ndarray, lens: Lens,
               unseen_opacity: float) -> np.ndarray:
    """(U,) the chance the camera at `camera_in_map` (optical frame, 4x4) sees each target."""
    rotation, position = camera_in_map[:3, :3], camera_in_map[:3, 3]
    optical = (record.targets - position) @ rotation
    z = optical[:, 2]
    out = np.zeros(len(record.targets))
    with np.errstate(divide="ignore", invalid="ignore"):
        u = lens.fx * optical[:, 0] / z + lens.cx
        v = lens.fy * optical[:, 1] / z + lens.cy
    distance = np.linalg.norm(optical, axis=1)
    framed = ((z > lens.min_range_m) & (distance < lens.max_range_m) & (u >= 0)
              & (u < lens.width) & (v >= 0) & (v < lens.height))
    if not framed.any():
        return out
    out[framed] = _clear_way(record, position, record.targets[framed], unseen_opacity)
    return out


def _clear_way(record: Record, camera: np.ndarray, targets: np.ndarray,
               unseen_opacity: float) -> np.ndarray:
    """The chance the line from `camera` to each target is clear, sampled every voxel from the
    camera up to a voxel short of the target (the target's own voxel does not hide it)."""
    step = record.voxel_m
    length = np.linalg.norm(targets - camera, axis=1)
    count = int(np.ceil(length.max() / step))
    t = np.arange(1, count + 1) * step  # (S,)
    direction = (targets - camera) / length[:, None]
    points = camera + direction[:, None, :] * t[None, :, None]  # (N, S, 3)
    states = record.state_at(points)
    before = t[None, :] < length[:, None] - step
    blocked = np.any(before & (states == VoxelState.OCCUPIED), axis=1)
    unseen = np.sum(before & (states == VoxelState.UNSEEN), axis=1)
    return np.where(blocked, 0.0, (1.0 - unseen_opacity) ** unseen)


def choose_views(seen: np.ndarray, already: np.ndarray | None, min_gain: float,
                 limit: int) -> tuple[list[int], list[float]]:
    """Greedily, the views (rows of `seen`, each target's chance that view sees it) that reveal
    the most targets not yet seen (`already`: each target's chance so far), each adding at least
    `min_gain` expected voxels; at most `limit`. Returns them, best first, with their gains."""
    missing = np.ones(seen.shape[1]) if already is None else 1.0 - already
    chosen: list[int] = []
    gains: list[float] = []
    while len(chosen) < limit:
        marginal = seen @ missing
        marginal[chosen] = -np.inf
        best = int(np.argmax(marginal)) if len(marginal) else 0
        if not len(marginal) or marginal[best] < min_gain:
            break
        chosen.append(best)
        gains.append(float(marginal[best]))
        missing = missing * (1.0 - seen[best])
    return chosen, gains
