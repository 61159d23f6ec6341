"""The map a planner or the CLI uses: the stored file when it still fits, else a fresh build.

A stored map fits when it was built from this URDF (same sha256), with the same configuration,
by the same map code (the sha256 of the modules its values come from, `MAP_SOURCES`).
"""

from __future__ import annotations

from pathlib import Path

from description import URDF_PATH
from services.harvest.reach.build import build_map
from services.harvest.reach.config import MapConfig, Progress
from services.harvest.reach.map_file import (
    DEFAULT_MAP_PATH,
    MapFileError,
    ReachabilityMap,
    load_map,
    stored_map_fits,
)


def load_or_build_map(path: Path | None = None, urdf_path: Path = URDF_PATH,
                      config: MapConfig | None = None,
                      progress: Progress | None = None) -> ReachabilityMap:
    """The cached map at `path` (default maps/indy7_husky.npz) if it fits (see above);
    otherwise build it, save it there and return it."""
    path = Path(path) if path is not None else DEFAULT_MAP_PATH
    config = config or MapConfig()
    if stored_map_fits(path, urdf_path, config):
        try:
            return load_map(path, urdf_path)
        except MapFileError:  # changed or damaged since the check: built again below
            pass
    built = build_map(config, urdf_path, progress)
    built.save(path)
    return built
