"""The map's harvestable decision, by any weighting of its stored indices and any percentile:
what rm and irm ask of every fruit (`services/harvest/selection.py`) and what the experiments'
Tables 1 and 2 evaluate from recorded attempts (`evaluation/experiment/`), one code for both."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from services.harvest.reach.map_file import ReachabilityMap

Weights = tuple[float, float, float]  # HI : RI : MI


@dataclass(frozen=True)
class MapCriterion:
    """The map's harvestable decision (Tables 1 and 2): a point whose voxel is reachable and
    whose score, the indices weighted HI:RI:MI (None: the CRS the map was built with), reaches
    the `percentile` of the scores of the map's reachable voxels."""

    weights: Weights | None = None
    percentile: float = 40.0

    def scores(self, indices: Mapping[str, np.ndarray]) -> np.ndarray:
        """The score of each entry of `indices` (arrays ri, mi, hi and crs): 0 where nothing is
        reachable, as the map's CRS."""
        if self.weights is None:
            return np.asarray(indices["crs"], float)
        hi, ri, mi = (np.asarray(indices[name], float) for name in ("hi", "ri", "mi"))
        w = np.asarray(self.weights, float)
        return np.where(ri > 0, (w[0] * hi + w[1] * ri + w[2] * mi) / w.sum(), 0.0)

    def threshold(self, rmap: ReachabilityMap) -> float:
        """The score at `percentile` over the map's reachable voxels (well under a millisecond:
        asked afresh each time)."""
        reachable = rmap.arrays["ri"] > 0
        values = self.scores({k: rmap.arrays[k][reachable] for k in ("ri", "mi", "hi", "crs")})
        return float(np.percentile(values, self.percentile)) if len(values) else float("inf")

    def passes(self, indices: Mapping[str, np.ndarray], threshold: float) -> np.ndarray:
        """(M,) True where the map calls the point harvestable: reachable, and its score at
        least `threshold` (this criterion's, `threshold(rmap)`, asked once for many calls)."""
        reachable = np.asarray(indices["ri"], float) > 0
        return reachable & (self.scores(indices) >= threshold)

    def describe(self) -> str:
        ratio = "CRS" if self.weights is None else ":".join(f"{w:g}" for w in self.weights)
        return f"{ratio} at the {self.percentile:g}th percentile"
