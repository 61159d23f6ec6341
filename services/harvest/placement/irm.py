"""The inverse reachability map (paper 3.4.5): every reachable map pose turned around.

A map pose is the tcp in the arm base, T_link0_tcp = (R, p). Its inverse T_tcp_link0 = (R^T,
-R^T p) is where the arm base stands, seen from the tcp: compose it with a harvest pose of the
tcp in the world and it gives an arm-base pose in the world from which the arm reaches that pose.
Each entry keeps where it came from (voxel, orientation), the pose itself, its joints and the
scores of its voxel, so candidates can be ranked and their grasps re-solved without the map.

The IRM is stored beside its map (`<map>.irm.npz`) with the map's own meta plus what was
inverted; a file whose map meta differs is rebuilt, never trusted.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from services.harvest.reach.map_file import MapFileError, ReachabilityMap

log = logging.getLogger(__name__)

IRM_FORMAT_VERSION = 1
IRM_ARRAYS = ("base_position", "base_quaternion", "tcp_position", "tcp_quaternion", "joints",
              "voxel", "orientation", "crs", "harvest_ok")


@dataclass(frozen=True)
class InverseReachabilityMap:
    """N entries, one per reachable map pose. Frames: base_* is link0 in the tcp frame; tcp_* is
    the original tcp pose in link0 (quaternions x, y, z, w)."""

    base_position: np.ndarray  # (N, 3)
    base_quaternion: np.ndarray  # (N, 4)
    tcp_position: np.ndarray  # (N, 3)
    tcp_quaternion: np.ndarray  # (N, 4)
    joints: np.ndarray  # (N, 6) the map's solution for the tcp pose
    voxel: np.ndarray  # (N,) map voxel index
    orientation: np.ndarray  # (N,) map orientation index
    crs: np.ndarray  # (N,) the voxel's composite score
    harvest_ok: np.ndarray  # (N,) the pose counts for HI: in the harvest cone, pre-grasp reached
    meta: dict

    def __len__(self) -> int:
        return len(self.voxel)

    def save(self, path: Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(self, name) for name in IRM_ARRAYS}
        with path.open("wb") as handle:
            np.savez(handle, meta=np.array(json.dumps(self.meta)), **arrays)
        return path


def build_irm(rmap: ReachabilityMap) -> InverseReachabilityMap:
    """Invert every reachable pose of `rmap`."""
    voxel, orientation = np.nonzero(rmap.reachable)
    position = rmap.pose_position[voxel, orientation].astype(float)
    quaternion = rmap.pose_quaternion[voxel, orientation].astype(float)
    rotation = Rotation.from_quat(quaternion)
    inverse = rotation.inv()
    return InverseReachabilityMap(
        base_position=-inverse.apply(position),
        base_quaternion=inverse.as_quat(),
        tcp_position=position,
        tcp_quaternion=rotation.as_quat(),
        joints=rmap.joints[voxel, orientation].astype(float),
        voxel=voxel.astype(np.int64),
        orientation=orientation.astype(np.int64),
        crs=rmap.crs[voxel].astype(float),
        harvest_ok=rmap.harvest_ok[voxel, orientation].astype(bool),
        meta={**rmap.meta, "irm": {"format_version": IRM_FORMAT_VERSION, "entries": len(voxel),
                                   "frames": "base_* = link0 in tcp; tcp_* = tcp in link0"}},
    )


def irm_path_for(map_path: Path) -> Path:
    """The IRM's file beside the map: maps/indy7_husky.npz -> maps/indy7_husky.irm.npz."""
    map_path = Path(map_path)
    return map_path.with_name(f"{map_path.stem}.irm.npz")


def _map_meta(meta: dict) -> dict:
    return {key: value for key, value in meta.items() if key != "irm"}


def load_irm(path: Path, rmap: ReachabilityMap) -> InverseReachabilityMap:
    """Read the IRM at `path`; MapFileError if it is unreadable or was built from another map."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {name: data[name] for name in IRM_ARRAYS}
    except (OSError, KeyError, ValueError) as exc:
        raise MapFileError(f"{path} is not an inverse reachability map: {exc}") from None
    if _map_meta(meta) != json.loads(json.dumps(rmap.meta)):
        raise MapFileError(f"{path} was inverted from another map than the one loaded")
    if meta.get("irm", {}).get("format_version") != IRM_FORMAT_VERSION:
        raise MapFileError(f"{path}: IRM format {meta.get('irm')} is not {IRM_FORMAT_VERSION}")
    return InverseReachabilityMap(**arrays, meta=meta)


def load_or_build_irm(rmap: ReachabilityMap, map_path: Path | None) -> InverseReachabilityMap:
    """The IRM stored beside `map_path` if it matches `rmap`; otherwise invert the map and store
    it there (when there is a path to store it at and the folder is writable)."""
    if map_path is not None:
        try:
            return load_irm(irm_path_for(map_path), rmap)
        except MapFileError:
            pass
    irm = build_irm(rmap)
    if map_path is not None:
        try:
            irm.save(irm_path_for(map_path))
        except OSError as exc:  # a read-only map folder: the IRM still serves from memory
            log.warning("cannot store the IRM beside %s (%s): kept in memory only", map_path,
                        exc.strerror or exc)
    return irm


def compose(harvest_position: np.ndarray, harvest_rotation: np.ndarray,
            irm: InverseReachabilityMap, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arm-base poses T_world_link0 = H * T_tcp_link0 for harvest poses H (paper eq. of 3.5.1):
    harvest_position (M, 3), harvest_rotation (M, 3, 3), paired with IRM entries `rows` (M,).
    Returns positions (M, 3) and rotations (M, 3, 3)."""
    base_rotation = Rotation.from_quat(irm.base_quaternion[rows]).as_matrix()
    rotation = harvest_rotation @ base_rotation
    position = harvest_position + np.einsum("mij,mj->mi", harvest_rotation,
                                            irm.base_position[rows])
    return position, rotation
