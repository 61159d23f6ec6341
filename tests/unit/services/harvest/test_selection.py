"""Which fruits each system attempts: on a small map made by hand, whose boundary, threshold
and choices are worked out here, and on the shipped map."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import description
from schemas.harvest import SkipReason
from services.harvest.config import LOOK_JOINTS
from services.harvest.reach.cache import load_or_build_map
from services.harvest.reach.criterion import MapCriterion
from services.harvest.reach.map_file import ReachabilityMap
from services.harvest.selection import select, views_towards, workspace_radius

CRS_40 = MapCriterion(percentile=40.0)  # the map's CRS as built
SHOULDER = np.array([0.0, 0.0, 0.0775 + 0.222])  # joint0 and joint1 origins in the URDF


@pytest.fixture(scope="module")
def rmap():
    return load_or_build_map()


# A map made by hand: six voxels 0.1 m apart in a row along x, from 0.3 m to 0.8 m ahead of
# ROW_SHOULDER; the last has no reachable pose (ri 0) though its CRS is the highest.
ROW_SHOULDER = np.array([0.0, 0.0, 0.3])
ROW_IDS = ["v0", "v1", "v2", "v3", "v4", "v5"]
ROW_POINTS = ROW_SHOULDER + np.array([[0.3 + 0.1 * i, 0.0, 0.0] for i in range(6)])
ROW_RI = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])
ROW_CRS = np.array([0.1, 0.5, 0.3, 0.2, 0.4, 0.9])
# Worked out by hand: the farthest voxel with ri > 0 is v4, 0.7 m from the shoulder. The
# reachable CRS values sorted are 0.1 0.2 0.3 0.4 0.5; the 40th percentile (linear, as numpy's
# default) sits at rank 0.4 * (5 - 1) = 1.6, i.e. 0.2 + 0.6 * (0.3 - 0.2) = 0.26.
ROW_RADIUS_M = 0.7
ROW_THRESHOLD = 0.26


def _row_map() -> ReachabilityMap:
    zeros = np.zeros(6)
    return ReachabilityMap(
        {"voxel_centers": ROW_POINTS, "ri": ROW_RI, "crs": ROW_CRS, "hi": ROW_CRS / 2,
         "mi": zeros, "manipulability": zeros},
        {"resolution": 0.1, "grid_shape": [6, 1, 1], "grid_origin": ROW_POINTS[0].tolist()})


def _attempted(candidates) -> list[str]:
    return sorted(c.fruit_id for c in candidates if c.attempt)


def test_the_workspace_boundary_is_the_farthest_reachable_voxel_from_the_shoulder() -> None:
    assert workspace_radius(_row_map(), ROW_SHOULDER) == pytest.approx(ROW_RADIUS_M)
    # seen from elsewhere the same voxels lie otherwise: 0.3 m behind, v4 is 1.0 m off
    assert workspace_radius(_row_map(), ROW_SHOULDER - [0.3, 0.0, 0.0]) == pytest.approx(1.0)


@pytest.mark.parametrize("system", ["rm", "irm"])
def test_rm_and_irm_attempt_the_reachable_fruits_at_the_40th_percentile_or_above(system) -> None:
    rmap = _row_map()
    assert rmap.threshold(40.0) == pytest.approx(ROW_THRESHOLD)
    chosen = {c.fruit_id: c for c in select(system, ROW_IDS, ROW_POINTS, ROW_SHOULDER, rmap,
                                            ROW_SHOULDER, ROW_RADIUS_M, CRS_40)}
    # CRS 0.5, 0.3 and 0.4 clear 0.26; 0.1 and 0.2 do not; v5 (0.9) has no reachable pose
    assert _attempted(chosen.values()) == ["v1", "v2", "v4"]
    assert chosen["v0"].reason == "score 0.100 below CRS at the 40th percentile (0.260)"
    assert chosen["v5"].crs == pytest.approx(0.9) and not chosen["v5"].attempt


def test_basic_measures_the_workspace_from_the_shoulder_not_the_camera() -> None:
    """The camera 0.9 m past v5, nowhere near the shoulder: from the camera v5 would be 0.4 m
    away (inside 0.7 m) and v0 0.9 m (outside); from the shoulder they are 0.8 m and 0.3 m."""
    camera = ROW_SHOULDER + np.array([1.2, 0.0, 0.0])
    chosen = select("basic", ROW_IDS, ROW_POINTS, camera, _row_map(), ROW_SHOULDER,
                    ROW_RADIUS_M, CRS_40)
    assert [c.fruit_id for c in chosen] == ["v5", "v4", "v3", "v2", "v1", "v0"]  # camera first
    assert _attempted(chosen) == ["v0", "v1", "v2", "v3", "v4"]  # CRS plays no part in basic
    assert chosen[0].reason == "outside the workspace (0.80 m from the shoulder, boundary 0.70 m)"


def test_on_the_shipped_map_rm_attempts_some_but_fewer_than_basic(rmap) -> None:
    points = SHOULDER + np.random.default_rng(0).uniform(-1.3, 1.3, (200, 3))
    ids = [f"f{i}" for i in range(len(points))]
    camera = SHOULDER + np.array([0.35, -0.19, 0.2])  # the camera stands off the shoulder
    radius = workspace_radius(rmap, SHOULDER)
    basic, rm = (select(system, ids, points, camera, rmap, SHOULDER, radius, CRS_40)
                 for system in ("basic", "rm"))
    assert 0 < sum(c.attempt for c in rm) < sum(c.attempt for c in basic) < len(ids)


def test_fruits_come_nearest_the_camera_first(rmap) -> None:
    points = np.array([[0.6, 0.0, 0.5], [0.3, 0.0, 0.5], [0.45, 0.1, 0.5]])
    camera = np.array([0.2, 0.0, 0.5])
    order = [c.fruit_id for c in select("basic", ["far", "near", "mid"], points, camera, rmap,
                                        SHOULDER, 1.2, CRS_40)]
    assert order == ["near", "mid", "far"]


@pytest.mark.parametrize(("system", "why"), [("basic", SkipReason.OUTSIDE_WORKSPACE),
                                            ("rm", SkipReason.BELOW_THRESHOLD),
                                            ("irm", SkipReason.BELOW_THRESHOLD)])
def test_a_fruit_left_out_carries_the_reason_of_the_rule_that_left_it(rmap, system, why) -> None:
    """irm plans stations for the fruits below the threshold alone: the skip reason says
    which they are."""
    points = SHOULDER + np.random.default_rng(1).uniform(-1.3, 1.3, (100, 3))
    chosen = select(system, [f"f{i}" for i in range(len(points))], points, SHOULDER, rmap,
                    SHOULDER, workspace_radius(rmap, SHOULDER), CRS_40)
    assert {c.skip for c in chosen if c.attempt} == {None}
    assert {c.skip for c in chosen if not c.attempt} == {why}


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


@pytest.mark.parametrize("system", ["rm", "irm"])
def test_a_fruit_the_map_passes_but_the_pick_cannot_grasp_is_not_attempted(system) -> None:
    blocked = ROW_POINTS[1]  # v1: CRS 0.5, the map's best
    candidates = select(system, ROW_IDS, ROW_POINTS, ROW_SHOULDER, _row_map(), ROW_SHOULDER,
                        ROW_RADIUS_M, CRS_40,
                        grasp_check=lambda _, p: not np.allclose(p, blocked))
    assert _attempted(candidates) == ["v2", "v4"]
    v1 = next(c for c in candidates if c.fruit_id == "v1")
    assert v1.skip is SkipReason.NO_GRASP and "surveyed trees" in v1.reason
    # the map's own verdict comes first: a fruit below the threshold keeps its reason
    v0 = next(c for c in candidates if c.fruit_id == "v0")
    assert v0.skip is SkipReason.BELOW_THRESHOLD


def test_basic_asks_no_grasp_check() -> None:
    def refuse(*_):
        raise AssertionError("basic attempts every fruit in the workspace")

    candidates = select("basic", ROW_IDS, ROW_POINTS, ROW_SHOULDER, _row_map(), ROW_SHOULDER,
                        ROW_RADIUS_M, CRS_40, grasp_check=refuse)
    assert _attempted(candidates) == ["v0", "v1", "v2", "v3", "v4"]


@pytest.mark.parametrize("system", ["basic", "rm", "irm"])
def test_no_system_attempts_a_fallen_fruit(system) -> None:
    # v2 passes every system's test (inside the boundary, CRS 0.3 over 0.26): lying on the
    # ground is the only thing against it
    fallen = np.array([fruit == "v2" for fruit in ROW_IDS])
    candidates = select(system, ROW_IDS, ROW_POINTS, ROW_SHOULDER, _row_map(), ROW_SHOULDER,
                        ROW_RADIUS_M, CRS_40, fallen=fallen)
    v2 = next(c for c in candidates if c.fruit_id == "v2")
    assert not v2.attempt and v2.skip is SkipReason.FALLEN
    assert "v4" in _attempted(candidates)
