"""The reachability map as data: the .npz file, its meta, queries and percentiles.

The file holds voxel_centers (V,3), pose_position (V,K,3), pose_quaternion (V,K,4) (x, y, z, w;
the pose solved, roll included), reachable (V,K), joints (V,K,6) (NaN where unreachable),
harvest_ok (V,K) (the poses HI counts), ri, mi, hi, manipulability, crs (V,), and meta: a JSON
string naming the URDF and its sha256, frames, grid, orientations, roll mode, tolerances,
weights and build time. Positions are in link0. A map is refused for any other URDF.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from description import ARM_BASE_FRAME, TOOL_FRAME, URDF_PATH
from services.harvest.reach.config import ACCEPT_ANGLE_TOL_RAD, ACCEPT_POSITION_TOL_M, MapConfig
from services.harvest.reach.workspace import PoseTargets, VoxelGrid

DEFAULT_MAP_PATH = URDF_PATH.resolve().parent.parent / "maps" / "indy7_husky.npz"
FORMAT_VERSION = 1
INDEX_NAMES = ("ri", "mi", "hi", "crs", "manipulability")
ARRAYS = ("voxel_centers", "pose_position", "pose_quaternion", "reachable", "joints",
          "harvest_ok", *INDEX_NAMES)


# The modules a map's values come from: a change to any of them makes a cached map stale.
HARVEST_PACKAGE = Path(__file__).resolve().parent.parent
MAP_SOURCES = ("arm/kinematics.py", "arm/ik.py", "arm/collision.py", "reach/workspace.py",
               "reach/config.py", "reach/indices.py", "reach/build.py")


class MapFileError(ValueError):
    """A map file that is missing, malformed, or built for another robot description."""


def urdf_sha256(urdf_path: Path = URDF_PATH) -> str:
    return hashlib.sha256(Path(urdf_path).read_bytes()).hexdigest()


def code_sha256() -> str:
    """One hash over the source of every module in MAP_SOURCES."""
    digest = hashlib.sha256()
    for name in MAP_SOURCES:
        digest.update(name.encode() + b"\0" + (HARVEST_PACKAGE / name).read_bytes())
    return digest.hexdigest()


def map_meta(config: MapConfig, urdf_path: Path, grid: VoxelGrid, seconds: float) -> dict:
    return {
        "format_version": FORMAT_VERSION,
        "urdf": Path(urdf_path).name,
        "urdf_sha256": urdf_sha256(urdf_path),
        "code_sha256": code_sha256(),
        "base_frame": ARM_BASE_FRAME,
        "tool_frame": TOOL_FRAME,
        "resolution": grid.resolution,
        "grid_shape": list(grid.shape),
        "grid_origin": list(grid.origin),
        "orientations": config.orientations,
        "roll": config.roll,
        "position_tolerance_m": ACCEPT_POSITION_TOL_M,
        "angle_tolerance_deg": float(np.rad2deg(ACCEPT_ANGLE_TOL_RAD)),
        "weights": {"hi": config.weights[0], "ri": config.weights[1], "mi": config.weights[2]},
        "config": asdict(config),
        "build_seconds": round(seconds, 3),
    }


@dataclass(frozen=True)
class ReachabilityMap:
    arrays: dict[str, np.ndarray]
    meta: dict[str, Any]

    @classmethod
    def from_build(cls, targets: PoseTargets, q: np.ndarray, reachable: np.ndarray,
                   quaternions: np.ndarray, indices: dict[str, np.ndarray],
                   meta: dict) -> ReachabilityMap:
        arrays = {
            "voxel_centers": targets.centers,
            "pose_position": targets.positions.astype(np.float32),
            "pose_quaternion": quaternions.astype(np.float32),
            "reachable": reachable,
            "joints": np.where(reachable[:, :, None], q, np.nan),
            **indices,
        }
        return cls(arrays, meta)

    def __getattr__(self, name: str) -> np.ndarray:
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    @property
    def grid(self) -> VoxelGrid:
        return VoxelGrid(float(self.meta["resolution"]), tuple(self.meta["grid_shape"]),
                         tuple(self.meta["grid_origin"]))

    @property
    def voxels(self) -> int:
        return int(self.arrays["reachable"].shape[0])

    @property
    def poses(self) -> int:
        return int(self.arrays["reachable"].size)

    @property
    def reachable_poses(self) -> int:
        return int(self.arrays["reachable"].sum())

    def summary(self) -> dict:
        return {"voxels": self.voxels, "poses": self.poses,
                "reachable_poses": self.reachable_poses,
                "reachable_voxels": int((self.arrays["ri"] > 0).sum()),
                "roll": self.meta["roll"], "seconds": self.meta["build_seconds"]}

    # ---- queries -------------------------------------------------------------------------

    def threshold(self, percentile: float, index: str = "crs") -> float:
        """The `index` value at `percentile` over the voxels with any reachable pose."""
        values = self.arrays[index][self.arrays["ri"] > 0]
        return float(np.percentile(values, percentile)) if len(values) else float("inf")

    def percentile_of(self, values: np.ndarray, index: str = "crs") -> np.ndarray:
        """Percentile rank (0..100) of each value among the reachable voxels' `index`."""
        ranked = np.sort(self.arrays[index][self.arrays["ri"] > 0])
        if len(ranked) == 0:
            return np.zeros(np.shape(values))
        return 100.0 * np.searchsorted(ranked, values, side="right") / len(ranked)

    def query(self, points: np.ndarray) -> dict[str, np.ndarray]:
        """RI, MI, HI, CRS, manipulability and CRS percentile of (M, 3) link0 points: an O(1)
        voxel lookup each; points outside the grid score 0 (voxel -1)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        if points.shape[1] != 3:
            raise ValueError(f"points must be (M, 3), got {points.shape}")
        voxel = self.grid.index_of(points)
        inside = voxel >= 0
        result: dict[str, np.ndarray] = {"voxel": voxel}
        for name in INDEX_NAMES:
            values = np.zeros(len(points))
            values[inside] = self.arrays[name][voxel[inside]]
            result[name] = values
        result["percentile"] = np.where(result["ri"] > 0, self.percentile_of(result["crs"]), 0.0)
        return result

    def harvestable(self, points: np.ndarray, percentile: float = 40.0) -> np.ndarray:
        """(M,) True where the point's voxel scores at least the CRS `percentile` threshold."""
        scores = self.query(points)
        return (scores["ri"] > 0) & (scores["crs"] >= self.threshold(percentile))

    # ---- files ---------------------------------------------------------------------------

    def save(self, path: Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        # A map half written (Ctrl-C, two builds at once) must never be mistaken for one.
        partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
        with partial.open("wb") as handle:
            arrays: dict[str, Any] = {"meta": np.array(json.dumps(self.meta)), **self.arrays}
            np.savez(handle, **arrays)
        os.replace(partial, path)
        return path

    def to_json(self) -> dict:
        """The paper's Figure 10 layout: per voxel its position, indices and reachable poses."""
        a = self.arrays
        voxels = []
        for v in np.flatnonzero(a["ri"] > 0):
            poses = [{"position": _rounded(a["pose_position"][v, k]),
                      "orientation": _rounded(a["pose_quaternion"][v, k]),
                      "joints": _rounded(a["joints"][v, k])}
                     for k in np.flatnonzero(a["reachable"][v])]
            voxels.append({"id": int(v), "position": _rounded(a["voxel_centers"][v]),
                           **{name.upper(): round(float(a[name][v]), 6) for name in INDEX_NAMES},
                           "poses": poses})
        return {"meta": self.meta, "voxels": voxels}

    def save_json(self, path: Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_json()))
        return path


def _rounded(values: np.ndarray) -> list[float]:
    return [round(float(x), 6) for x in values]


def load_map(path: Path, urdf_path: Path = URDF_PATH) -> ReachabilityMap:
    """Read a map file; MapFileError if it is missing, malformed or for another URDF."""
    return ReachabilityMap(*_read(path, urdf_path, ARRAYS))


def read_meta(path: Path, urdf_path: Path = URDF_PATH) -> dict:
    """A map file's meta alone, its arrays left on disk; MapFileError as load_map."""
    return _read(path, urdf_path, ())[1]


def stored_map_fits(path: Path, urdf_path: Path = URDF_PATH,
                    config: MapConfig | None = None) -> bool:
    """Whether the map at `path` was built from this URDF, with `config` (default: the
    default), by this map code: then it need not be built again."""
    try:
        meta = read_meta(path, urdf_path)
    except MapFileError:
        return False
    config_json = json.loads(json.dumps(asdict(config or MapConfig())))
    return meta.get("config") == config_json and meta.get("code_sha256") == code_sha256()


def _read(path: Path, urdf_path: Path,
          names: tuple[str, ...]) -> tuple[dict[str, np.ndarray], dict]:
    path = Path(path)
    if not path.is_file():
        raise MapFileError(f"no map file at {path} (build one with `orchard map build`)")
    try:
        # an .npz member is read when it is asked for: the meta alone costs no arrays
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {name: data[name] for name in names}
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise MapFileError(f"{path} is not a reachability map: {exc}") from None
    expected = urdf_sha256(urdf_path)
    if meta.get("urdf_sha256") != expected:
        raise MapFileError(
            f"{path} was built for {meta.get('urdf')} sha256 {meta.get('urdf_sha256', '?')[:12]}, "
            f"not {Path(urdf_path).name} sha256 {expected[:12]}: rebuild it")
    return arrays, meta
