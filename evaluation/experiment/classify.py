"""Tables 1 and 2 as a classification of the map's "harvestable" decision against what really
happened, from one exhaustive pass a world (basic in the lane alone: every perceived fruit
inside the workspace boundary attempted, nearest first, each attempt recorded with its voxel's
indices, its judged outcome and its mission seconds).

A configuration (basic; or an index weighting and a percentile, `MapCriterion`, the harvest
service's own decision) selects some of the pass's attempts; its row is computed from them:

- `harvested`: true fruits a selected attempt put in the bin (the attempt's own grasp, and the
  simulator's count of the bin);
- `success_rate` = harvested / the world's fruits; `error_rate` = selected attempts that did not
  harvest / fruits; `precision` = harvesting selected attempts / selected attempts;
- `recall_vs_pass` = harvested / the true fruits the pass harvested (the positives: what
  really could be harvested from the stops);
- `hits` (selected attempts that harvested), `fruits` and `positives`: the rates' counts,
  which the tables pool over worlds;
- `seconds`: the pass's mission time less the attempts left out (their recorded seconds): the
  driving, looking and selected picks a mission of that configuration would spend.

The pass cannot say what a selected fruit it did not attempt would have done (basic leaves
out what lies outside the workspace sphere; the map's reachable voxels reach a little past a
sphere's boundary point by half a voxel at most): `selected_unattempted` counts those, which
the row leaves out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.harvest.reach.criterion import MapCriterion, Weights

INDICES = ("ri", "mi", "hi", "crs")


@dataclass(frozen=True)
class Configuration:
    """basic (no criterion), or the map's decision by `criterion`; `label` names its family
    (basic, RI, MI or a ratio like 5:3:2)."""

    label: str
    criterion: MapCriterion | None = None

    @property
    def percentile(self) -> float | None:
        return None if self.criterion is None else self.criterion.percentile

    @property
    def key(self) -> str:
        if self.criterion is None:
            return "basic"
        weights = self.criterion.weights
        ratio = "crs" if weights is None else ":".join(f"{w:g}" for w in weights)
        return f"{ratio}@{self.criterion.percentile:g}"


def ratio_label(weights: Weights) -> str:
    return ":".join(f"{w:g}" for w in weights)


def thresholds(configurations: list[Configuration], rmap) -> dict[str, float]:
    """Each configuration's threshold over the map, recorded with the passes so the tables can
    be rebuilt from the runs alone."""
    return {c.key: c.criterion.threshold(rmap) for c in configurations
            if c.criterion is not None}


def classify(report: dict, configuration: Configuration, threshold: float | None) -> dict:
    """The row of `configuration` from a pass's judged report (`decisions`, `fruits`,
    `mission_seconds`)."""
    decisions = [d for d in report["decisions"] if not d["station"] and d["side"] == "lane"]
    attempted = [d for d in decisions if d["attempted"]]
    left_out = [d for d in decisions if not d["attempted"] and d["ri"] is not None]
    chosen, unattempted = _selected(attempted, configuration, threshold), 0
    if configuration.criterion is not None and left_out:
        unattempted = int(_selected(left_out, configuration, threshold).sum())
    succeeded = np.array([_succeeded(d) for d in attempted], bool)
    positives = {d["true_fruit"] for d, ok in zip(attempted, succeeded, strict=True) if ok}
    harvested = {d["true_fruit"] for d, ok, pick in zip(attempted, succeeded, chosen,
                                                        strict=True) if ok and pick}
    selected, hits = int(chosen.sum()), int((chosen & succeeded).sum())
    fruits = max(int(report["fruits"]), 1)
    seconds = np.array([d["sim_seconds"] for d in attempted], float)
    return {
        "configuration": configuration.label, "percentile": configuration.percentile,
        "attempts": selected, "hits": hits, "harvested": len(harvested),
        "fruits": int(report["fruits"]), "positives": len(positives),
        "failed_attempts": selected - hits,
        "success_rate": len(harvested) / fruits,
        "error_rate": (selected - hits) / fruits,
        "precision": hits / selected if selected else None,
        "recall_vs_pass": len(harvested) / len(positives) if positives else None,
        "seconds": float(report["mission_seconds"]) - float(seconds[~chosen].sum()),
        "selected_unattempted": unattempted,
    }


def _succeeded(decision: dict) -> bool:
    return decision["outcome"] == "harvested" and bool(decision["in_bin"])


def _selected(decisions: list[dict], configuration: Configuration,
              threshold: float | None) -> np.ndarray:
    if configuration.criterion is None:
        return np.ones(len(decisions), bool)
    if threshold is None:
        raise ValueError(f"no threshold recorded for {configuration.key}")
    indices = {name: np.array([d[name] if d[name] is not None else 0.0 for d in decisions],
                              float) for name in INDICES}
    return configuration.criterion.passes(indices, threshold)


def real_row(report: dict, pass_report: dict, label: str, percentile: float | None) -> dict:
    """The row a real mission of a configuration gave, with `classify`'s definitions (recall
    against the same world's pass), to put beside the estimate."""
    attempted = [d for d in report["decisions"] if d["attempted"]]
    positives = {d["true_fruit"] for d in pass_report["decisions"]
                 if d["attempted"] and _succeeded(d)}
    harvested = {d["true_fruit"] for d in attempted if _succeeded(d)}
    hits = sum(_succeeded(d) for d in attempted)
    fruits = max(int(report["fruits"]), 1)
    return {
        "configuration": label, "percentile": percentile, "attempts": len(attempted),
        "harvested": len(harvested), "failed_attempts": len(attempted) - hits,
        "success_rate": len(harvested) / fruits, "error_rate": (len(attempted) - hits) / fruits,
        "precision": hits / len(attempted) if attempted else None,
        "recall_vs_pass": len(harvested & positives) / len(positives) if positives else None,
        "seconds": float(report["mission_seconds"]), "selected_unattempted": 0,
    }
