"""The map's harvestable decision by any weights and percentile, on a map made by hand whose
scores and thresholds are worked out here, and on the shipped map against its built CRS."""

from __future__ import annotations

import numpy as np
import pytest

from services.harvest.reach.criterion import MapCriterion
from services.harvest.reach.map_file import ReachabilityMap

# Five voxels; the last has no reachable pose (ri 0), so it never counts, whatever its indices.
HI = np.array([0.0, 0.5, 1.0, 0.2, 0.9])
RI = np.array([0.8, 0.2, 0.4, 0.6, 0.0])
MI = np.array([0.5, 0.9, 0.1, 0.3, 0.9])
CRS = np.array([0.11, 0.22, 0.33, 0.44, 0.55])  # "as built": unrelated to the weights on purpose


def _hand_map() -> ReachabilityMap:
    return ReachabilityMap({"ri": RI, "mi": MI, "hi": HI, "crs": CRS}, {})


def test_ri_alone_ranks_by_ri_and_thresholds_over_the_reachable_voxels_only() -> None:
    # RI alone: the reachable scores 0.8 0.2 0.4 0.6, sorted 0.2 0.4 0.6 0.8; the 50th
    # percentile (linear) sits at rank 1.5: 0.4 + 0.5 * (0.6 - 0.4) = 0.5.
    criterion = MapCriterion((0, 1, 0), 50.0)
    assert criterion.threshold(_hand_map()) == pytest.approx(0.5)
    assert criterion.passes({"ri": RI, "mi": MI, "hi": HI, "crs": CRS},
                            0.5).tolist() == [True, False, False, True, False]


def test_a_ratio_weights_hi_ri_mi_in_that_order_and_normalises() -> None:
    # 5:3:2 by hand: (5 hi + 3 ri + 2 mi) / 10
    expected = [(0 + 2.4 + 1.0) / 10, (2.5 + 0.6 + 1.8) / 10, (5 + 1.2 + 0.2) / 10,
                (1.0 + 1.8 + 0.6) / 10, 0.0]
    scores = MapCriterion((5, 3, 2)).scores({"ri": RI, "mi": MI, "hi": HI, "crs": CRS})
    assert scores.tolist() == pytest.approx(expected)
    # 0.34 0.49 0.64 0.34 over the reachable ones; the 40th percentile at rank 1.2 of
    # 0.34 0.34 0.49 0.64: 0.34 + 0.2 * 0.15 = 0.37
    assert MapCriterion((5, 3, 2), 40.0).threshold(_hand_map()) == pytest.approx(0.37)


def test_no_weights_is_the_crs_the_map_was_built_with() -> None:
    # reachable CRS 0.11 0.22 0.33 0.44; the 25th percentile at rank 0.75: 0.1925
    criterion = MapCriterion(None, 25.0)
    assert criterion.threshold(_hand_map()) == pytest.approx(0.1925)
    assert criterion.passes({"ri": RI, "mi": MI, "hi": HI, "crs": CRS},
                            0.1925).tolist() == [False, True, True, True, False]


def test_a_higher_percentile_lets_fewer_through() -> None:
    indices = {"ri": RI, "mi": MI, "hi": HI, "crs": CRS}
    counts = []
    for p in (0, 30, 60, 100):
        criterion = MapCriterion((0, 0, 1), p)
        counts.append(int(criterion.passes(indices, criterion.threshold(_hand_map())).sum()))
    assert counts == [4, 3, 2, 1]  # MI 0.5 0.9 0.1 0.3 over the reachable voxels


def test_a_built_maps_weights_rebuild_its_crs(small_map) -> None:
    """The map's CRS is 5:3:2 of its own indices: the weights given explicitly must agree."""
    rmap = small_map
    built = rmap.meta["weights"]
    weights = (built["hi"], built["ri"], built["mi"])
    arrays = rmap.arrays
    assert MapCriterion(weights).scores(arrays) == pytest.approx(arrays["crs"], abs=1e-9)
    assert MapCriterion(weights, 40).threshold(rmap) == pytest.approx(rmap.threshold(40.0))
