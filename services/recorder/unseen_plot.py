"""A recording's picture of what a tree's stops left unseen and where irm went to look: the unseen
canopy voxels perception published (its `canopy_markers`, the first and the last of the tree),
top and side views, with the base poses of the tree's nominal stop and its view stations from the
mission's result. What Foxglove's 3D panel shows of the same topics, as a file."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on a robot or in CI

import matplotlib.pyplot as plt
import numpy as np

from services.recorder.replay import RecordingError, messages_in_log_order


def _unseen(path: Path, tree_id: str) -> list[np.ndarray]:
    """The tree's unseen voxel centres, one array per time perception published them (each
    cube a vertical run of voxels as wide as one)."""
    out = []
    for topic, _, data in messages_in_log_order(path):
        if topic.endswith("/perception/canopy_markers"):
            for entity in json.loads(data).get("entities", []):
                if entity["id"] == f"unseen/{tree_id}":
                    out.append(voxel_centres(entity["cubes"]))
    return out


def voxel_centres(cubes: list[dict]) -> np.ndarray:
    """The centres of the voxels that make up `cubes` (N, 3)."""
    centres = []
    for cube in cubes:
        x, y, z = (cube["pose"]["position"][k] for k in "xyz")
        voxel, height = cube["size"]["x"], cube["size"]["z"]
        count = max(1, round(height / voxel))
        for offset in (np.arange(count) - (count - 1) / 2) * voxel:
            centres.append((x, y, z + offset))
    return np.array(centres, float).reshape(-1, 3)


def _stops(path: Path, tree_id: str) -> list[dict]:
    for topic, _, data in messages_in_log_order(path):
        if topic.endswith("/control/mission/_action/result"):
            result = json.loads(data).get("result") or {}
            return [s for s in result.get("stops", []) if s["tree_id"] == tree_id]
    return []


def plot_unseen(path: Path, tree_id: str, out: Path) -> dict:
    """Write the picture (top view, unseen voxels per column of the canopy, first published and
    last); the unseen voxel counts it shows."""
    records = _unseen(path, tree_id)
    if not records:
        raise RecordingError(f"{path}: no unseen canopy of {tree_id} recorded (an irm mission "
                             "in one lane publishes it)")
    first, last = records[0], records[-1]
    stops = _stops(path, tree_id)
    low, high = np.vstack(records).min(axis=0), np.vstack(records).max(axis=0)
    step = float(np.min(np.diff(np.unique(first[:, 0])))) if len(first) > 1 else 0.05
    edges = [np.arange(low[k] - step / 2, high[k] + step, step) for k in (0, 1)]
    counts = [np.histogram2d(r[:, 0], r[:, 1], bins=edges)[0] for r in (first, last)]
    top = max(float(c.max()) for c in counts) or 1.0
    extent = (edges[0][0], edges[0][-1], edges[1][0], edges[1][-1])
    figure, axes = plt.subplots(1, 2, figsize=(11, 5.5), layout="constrained")
    titles = (f"after the stop's first views: {len(first)} unseen",
              f"at the end: {len(last)} unseen")
    for ax, count, title in zip(axes, counts, titles, strict=True):
        image = ax.imshow(count.T, origin="lower", extent=extent, cmap="Purples", vmin=0,
                          vmax=top)
        for stop in stops:
            t = stop["target"]
            ax.arrow(t["x"], t["y"], 0.25 * np.cos(t["yaw"]), 0.25 * np.sin(t["yaw"]),
                     width=0.03, color="orange" if stop["station"] else "black")
        ax.set_title(f"{tree_id} {title}", fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
        ax.autoscale()
    figure.colorbar(image, ax=list(axes), shrink=0.8, label="unseen canopy voxels in the column")
    figure.suptitle("black: the nominal stop; orange: stations (views and grasps)", fontsize=9)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return {"tree": tree_id, "unseen_first": len(first), "unseen_last": len(last),
            "published": len(records), "stops": len(stops)}
