"""The unseen canopy as the recording shows it: vertical runs of voxels as cubes, read back by
the unseen plot as the very voxels they cover, checked against the record voxel by voxel."""

from __future__ import annotations

import numpy as np

from schemas.base import Time
from schemas.perception import SceneEntity
from services.perception.canopy import CanopySettings, TreeCanopy
from services.perception.markers import unseen_canopy
from services.recorder.unseen_plot import voxel_centres
from tests.unit.services.perception.test_canopy import tree


def _record(seed: int) -> TreeCanopy:
    record = TreeCanopy(tree(), CanopySettings(voxel_m=0.05, margin_m=0.0))
    record.touched = np.random.default_rng(seed).random(record.shape) < 0.4
    return record


def _runs_by_hand(unseen: np.ndarray) -> int:
    runs = 0
    for column in unseen.reshape(-1, unseen.shape[2]):
        runs += sum(1 for k, v in enumerate(column) if v and (k == 0 or not column[k - 1]))
    return runs


def test_the_cubes_cover_exactly_the_unseen_canopy_voxels_one_cube_a_vertical_run() -> None:
    record = _record(3)
    entity = SceneEntity.model_validate(unseen_canopy(Time.now(), [record], "map")["entities"][0])
    cubes = [c.model_dump() for c in entity.cubes]
    unseen = ~record.touched & record.canopy
    expected = record.origin + np.argwhere(unseen) * record.voxel_m
    shown = voxel_centres(cubes)
    assert len(cubes) == _runs_by_hand(unseen) < int(unseen.sum())
    assert len(shown) == int(unseen.sum())
    order = np.lexsort(shown.T[::-1])
    np.testing.assert_allclose(shown[order], expected[np.lexsort(expected.T[::-1])],
                               atol=1e-9)


def test_a_record_with_nothing_unseen_shows_no_cube() -> None:
    record = _record(4)
    record.touched[:] = True
    assert unseen_canopy(Time.now(), [record], "map")["entities"][0]["cubes"] == []
