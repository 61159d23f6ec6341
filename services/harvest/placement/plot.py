"""Pictures of a base plan like the paper's Figures 16-18 and 23-28, top view of the row.

Panel 1: every fruit's surviving candidate base positions (one colour per fruit) over the
occupancy of the world (trunks, posts, crates). Panel 2 (paper method): the K-Means clusters with
their convex hulls and the overlap regions (red hulls). Last panel: the chosen stations (footprint,
yaw, lines to their fruits) in drive order from the start.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display on a robot or in CI

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Circle, Polygon
from scipy.spatial import ConvexHull, QhullError

from schemas.footprint import FOOTPRINT_LENGTH, FOOTPRINT_WIDTH
from schemas.world import World
from services.harvest.placement.fruits_and_stations import BasePlan, FruitTarget
from services.harvest.reach.plot import save_figure


def _world(axes, world: World, fruits: list[FruitTarget]) -> None:
    for tree in world.trees:
        axes.add_patch(Circle(tree.trunk.position, tree.trunk.radius, color="saddlebrown"))
        axes.add_patch(Circle(tree.canopy.center[:2], tree.canopy.radii[1], fill=False,
                              color="green", alpha=0.3))
    for obstacle in world.obstacles:
        axes.add_patch(Polygon(_rectangle(obstacle.center[0], obstacle.center[1], obstacle.yaw,
                                          obstacle.size[0], obstacle.size[1]), color="grey"))
    positions = np.array([f.position for f in fruits]).reshape(-1, 3)
    axes.scatter(positions[:, 0], positions[:, 1], c="red", s=12, marker="o", zorder=5)
    b = world.bounds
    axes.set_xlim(b.x_min, b.x_max)
    axes.set_ylim(b.y_min, b.y_max)
    axes.set_aspect("equal")


def _rectangle(x: float, y: float, yaw: float, length: float, width: float) -> np.ndarray:
    corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * [length / 2, width / 2]
    c, s = np.cos(yaw), np.sin(yaw)
    return corners @ np.array([[c, s], [-s, c]]) + [x, y]


def _hull(axes, points: np.ndarray, color: str, alpha: float) -> None:
    if len(points) < 3:
        return
    try:
        hull = ConvexHull(points)
    except QhullError:
        return
    axes.add_patch(Polygon(points[hull.vertices], color=color, alpha=alpha))


def draw_plan(plan: BasePlan, world: World, fruits: list[FruitTarget], out: Path) -> Path:
    panels = 3 if plan.grouping is not None else 2
    figure, axes = plt.subplots(panels, 1, figsize=(16, 4.2 * panels))
    colours = plt.get_cmap("tab20")
    _world(axes[0], world, fruits)
    for n, candidates in enumerate(plan.candidates.values()):
        axes[0].scatter(candidates.x, candidates.y, s=2, color=colours(n % 20), alpha=0.6)
    axes[0].set_title("candidate base positions per fruit (after every filter)")
    if plan.grouping is not None:
        grouping, panel = plan.grouping, axes[1]
        _world(panel, world, fruits)
        for label in np.unique(grouping.clusters):
            members = grouping.cloud.xy[grouping.clusters == label]
            _hull(panel, members, colours(int(label) % 20), 0.25)
        for region in grouping.regions:
            _hull(panel, grouping.cloud.xy[region.points], "red", 0.5)
        panel.set_title(f"K-Means clusters and {len(grouping.regions)} overlap regions (red)")
    _stations(axes[-1], plan, world, fruits)
    return save_figure(figure, out)


def _stations(axes, plan: BasePlan, world: World, fruits: list[FruitTarget]) -> None:
    _world(axes, world, fruits)
    where = {f.id: f.position for f in fruits}
    route = [(world.robot_start.x, world.robot_start.y)]
    for n, station in enumerate(plan.stations):
        x, y, yaw = station.base
        route.append((x, y))
        axes.add_patch(Polygon(_rectangle(x, y, yaw, FOOTPRINT_LENGTH, FOOTPRINT_WIDTH),
                               fill=False, color="navy"))
        axes.arrow(x, y, 0.4 * np.cos(yaw), 0.4 * np.sin(yaw), width=0.02, color="navy")
        axes.annotate(str(n + 1), (x, y), fontsize=8)
        for fruit_id in station.fruit_ids:
            fx, fy, _ = where[fruit_id]
            axes.plot([x, fx], [y, fy], color="navy", linewidth=0.6)
    route_array = np.array(route)
    axes.plot(route_array[:, 0], route_array[:, 1], "--", color="orange", linewidth=1)
    axes.set_title(f"{plan.method}: {len(plan.stations)} stations, drive "
                   f"{plan.drive_length_m:.1f} m, {len(plan.unreachable)} unreachable")
