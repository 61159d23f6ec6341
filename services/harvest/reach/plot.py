"""Figure 11 of the paper: the map's voxels in 3D coloured red (low) to blue (high), plus slices."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on a robot or in CI

import matplotlib.pyplot as plt
import numpy as np

from services.harvest.reach.map_file import INDEX_NAMES, ReachabilityMap

COLORMAP = "RdYlBu"  # red = low, blue = high, as in the paper
LABELS = {"ri": "Reachability Index", "mi": "Manipulability Isotropy",
          "hi": "Harvestability Index", "crs": "Composite Reachability Score",
          "manipulability": "Manipulability"}


def draw_map(rmap: ReachabilityMap, out: Path, index: str = "crs") -> Path:
    """Write a PNG: a 3D view of the reachable voxels and three slices through the arm base."""
    if index not in INDEX_NAMES:
        raise ValueError(f"unknown index {index!r}; choose from {', '.join(INDEX_NAMES)}")
    values = rmap.arrays[index]
    reachable = rmap.ri > 0
    low, high = (float(values[reachable].min()), float(values[reachable].max())) \
        if reachable.any() else (0.0, 1.0)
    figure = plt.figure(figsize=(15, 9.5))
    axes3d = figure.add_subplot(2, 3, (1, 5), projection="3d")
    centers = rmap.voxel_centers[reachable]
    scatter = axes3d.scatter(centers[:, 0], centers[:, 1], centers[:, 2], c=values[reachable],
                             cmap=COLORMAP, vmin=low, vmax=high, s=9, marker="s",
                             depthshade=False, alpha=0.55)
    axes3d.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", box_aspect=(1, 1, 0.7),
               title=f"{LABELS[index]}: {int(reachable.sum())} reachable voxels (link0 frame)")
    figure.colorbar(scatter, ax=axes3d, shrink=0.6, label=index.upper())
    for position, (axis, name) in zip((3, 6), ((1, "y"), (2, "z")), strict=True):
        _slice(figure.add_subplot(2, 3, position), rmap, values, axis, name, low, high)
    figure.suptitle(f"Reachability map ({rmap.meta['roll']} roll, {rmap.meta['resolution']} m "
                    f"voxels, {rmap.meta['orientations']} orientations)")
    return save_figure(figure, out)


def save_figure(figure, out: Path) -> Path:
    """Lay the figure out, write it as `out` (its folder made if need be) and free it."""
    figure.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out


def _slice(axes, rmap: ReachabilityMap, values: np.ndarray, axis: int, name: str,
           low: float, high: float) -> None:
    """The layer of voxels nearest the arm base (y = 0) or the shoulder height (z)."""
    grid = rmap.grid
    shape = grid.shape
    level = 0.0 if axis == 1 else 0.3
    layer = int(np.clip(round((level - grid.origin[axis]) / grid.resolution), 0,
                        shape[axis] - 1))
    cube = np.where(rmap.ri > 0, values, np.nan).reshape(shape)
    plane = np.take(cube, layer, axis=axis)
    others = [a for a in range(3) if a != axis]
    extent = []
    for a in others:
        start = grid.origin[a] - grid.resolution / 2
        extent += [start, start + shape[a] * grid.resolution]
    image = axes.imshow(plane.T, origin="lower", extent=extent, cmap=COLORMAP, vmin=low,
                        vmax=high, interpolation="nearest")
    axes.plot(0.0, 0.0, "k+", markersize=10)
    names = "xyz"
    height = grid.origin[axis] + layer * grid.resolution
    axes.set(xlabel=f"{names[others[0]]} (m)", ylabel=f"{names[others[1]]} (m)",
             title=f"slice {name} = {height:+.2f} m")
    axes.figure.colorbar(image, ax=axes, shrink=0.8)
