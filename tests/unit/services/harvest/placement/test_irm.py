"""The inverse reachability map: inversion, composition, and its file beside the map."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from services.harvest.placement.irm import (
    InverseReachabilityMap,
    build_irm,
    compose,
    irm_path_for,
    load_irm,
    load_or_build_irm,
)
from services.harvest.reach.build import build_map
from services.harvest.reach.config import MapConfig
from services.harvest.reach.map_file import MapFileError, ReachabilityMap

SMALL = MapConfig(resolution=0.16, orientations=12, seed_samples=60_000)


@pytest.fixture(scope="module")
def rmap() -> ReachabilityMap:
    return build_map(SMALL)


def test_every_reachable_pose_is_inverted(rmap):
    irm = build_irm(rmap)
    assert len(irm) == rmap.reachable_poses > 0
    assert irm.meta["urdf_sha256"] == rmap.meta["urdf_sha256"]
    # composing an entry with its own tcp pose puts the arm base back at the origin
    rows = np.arange(0, len(irm), max(1, len(irm) // 50))
    position, rotation = compose(irm.tcp_position[rows],
                                 Rotation.from_quat(irm.tcp_quaternion[rows]).as_matrix(),
                                 irm, rows)
    assert np.allclose(position, 0.0, atol=1e-9)
    assert np.allclose(rotation, np.eye(3), atol=1e-9)


def test_stored_beside_the_map_and_refused_for_another_map(rmap, tmp_path):
    map_path = tmp_path / "m.npz"
    rmap.save(map_path)
    irm = load_or_build_irm(rmap, map_path)
    assert irm_path_for(map_path) == tmp_path / "m.irm.npz"
    loaded = load_irm(irm_path_for(map_path), rmap)
    assert np.array_equal(loaded.voxel, irm.voxel)
    other = ReachabilityMap(rmap.arrays, {**rmap.meta, "build_seconds": -1.0})
    with pytest.raises(MapFileError, match="another map"):
        load_irm(irm_path_for(map_path), other)
    rebuilt = load_or_build_irm(other, map_path)
    assert json.dumps(rebuilt.meta["build_seconds"]) == "-1.0"


def test_kept_in_memory_when_the_map_folder_is_read_only(rmap, tmp_path, monkeypatch, caplog):
    def refuse(self, path):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(InverseReachabilityMap, "save", refuse)
    irm = load_or_build_irm(rmap, tmp_path / "m.npz")
    assert len(irm) == rmap.reachable_poses
    assert not irm_path_for(tmp_path / "m.npz").exists()
    assert "kept in memory" in caplog.text
