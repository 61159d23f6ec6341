"""Which fruits each system attempts, against the map's own figures recomputed here."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import description
from services.harvest.config import LOOK_JOINTS
from services.harvest.reach.cache import load_or_build_map
from services.harvest.selection import select, views_towards, workspace_radius

SHOULDER = np.array([0.0, 0.0, 0.0775 + 0.222])  # joint0 and joint1 origins in the URDF


@pytest.fixture(scope="module")
def rmap():
    return load_or_build_map()


def test_basic_takes_the_sphere_and_rm_the_percentile(rmap) -> None:
    rng = np.random.default_rng(0)
    points = SHOULDER + rng.uniform(-1.3, 1.3, (200, 3))
    ids = [f"f{i}" for i in range(len(points))]
    radius = workspace_radius(rmap, SHOULDER)
    centres = rmap.voxel_centers[rmap.ri > 0]
    assert radius == pytest.approx(np.max(np.linalg.norm(centres - SHOULDER, axis=1)))
    basic = {c.fruit_id: c for c in select("basic", ids, points, SHOULDER, rmap, SHOULDER,
                                           radius, 40.0)}
    rm = {c.fruit_id: c for c in select("rm", ids, points, SHOULDER, rmap, SHOULDER, radius,
                                        40.0)}
    crs_values = np.sort(rmap.crs[rmap.ri > 0])
    threshold = crs_values[int(np.ceil(0.4 * (len(crs_values) - 1)))]  # numpy's linear rule
    scores = rmap.query(points)
    for i, fruit_id in enumerate(ids):
        inside = np.linalg.norm(points[i] - SHOULDER) <= radius
        assert basic[fruit_id].attempt == inside
        clears = scores["ri"][i] > 0 and scores["crs"][i] >= np.percentile(crs_values, 40)
        assert rm[fruit_id].attempt == clears
    assert 0 < sum(c.attempt for c in rm.values()) < sum(c.attempt for c in basic.values())
    assert threshold == pytest.approx(np.percentile(crs_values, 40), abs=0.05)


def test_fruits_come_nearest_the_camera_first(rmap) -> None:
    points = np.array([[0.6, 0.0, 0.5], [0.3, 0.0, 0.5], [0.45, 0.1, 0.5]])
    camera = np.array([0.2, 0.0, 0.5])
    order = [c.fruit_id for c in select("basic", ["far", "near", "mid"], points, camera, rmap,
                                        SHOULDER, 1.2, 40.0)]
    assert order == ["near", "mid", "far"]


def _camera_axis_in_link0(q) -> tuple[np.ndarray, np.ndarray]:
    """The tcp's position and approach axis (z) in link0, by Pinocchio on the URDF."""
    model = pin.buildModelFromUrdf(str(description.URDF_PATH))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    tcp = (data.oMf[model.getFrameId(description.ARM_BASE_FRAME)].inverse()
           * data.oMf[model.getFrameId(description.TOOL_FRAME)])
    return tcp.translation, tcp.rotation[:, 2]


@pytest.mark.parametrize("k", [0, 4, 8])
def test_a_station_looks_from_the_views_that_point_nearest_the_fruits(k: int) -> None:
    position, axis = _camera_axis_in_link0(LOOK_JOINTS[k])
    target = position + 0.7 * axis  # straight ahead of view k
    chosen = views_towards(LOOK_JOINTS, target, 3)
    assert chosen[0] == LOOK_JOINTS[k] and len(chosen) == 3

    def angle(q) -> float:
        p, a = _camera_axis_in_link0(q)
        return float(np.arccos(np.clip(a @ (target - p) / np.linalg.norm(target - p), -1, 1)))

    others = sorted(LOOK_JOINTS, key=angle)
    assert list(chosen) == others[:3]
