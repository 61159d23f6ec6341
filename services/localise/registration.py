"""Scan-to-map registration on the likelihood field: Gauss-Newton steps that pull a pose until
the scan's returns lie on the surveyed solids (the sum of their squared distances, returns
farther than `inlier_m` left out as clutter). The particle filter finds the right basin, robust
to a wrong start; this finds its bottom, more finely than a cloud of a few hundred particles."""

from __future__ import annotations

import numpy as np

from services.localise.field import LikelihoodField
from services.localise.particles import compose

DAMPING = 1e-6  # keeps a step finite where the returns pin the pose in fewer than 3 directions


def register(field: LikelihoodField, points: np.ndarray, pose: np.ndarray, inlier_m: float,
             iterations: int = 8) -> np.ndarray:
    """The pose (x, y, yaw) near `pose` that puts `points` ((n, 2), in the base's frame) nearest
    the solids; `pose` itself where no step lowers the cost."""
    best, best_cost = pose, _cost(field, points, pose, inlier_m)
    for _ in range(iterations):
        step = _step(field, points, best, inlier_m)
        if step is None:
            break
        candidate = best + step
        cost = _cost(field, points, candidate, inlier_m)
        if cost >= best_cost:
            break
        best, best_cost = candidate, cost
    return best


def _world(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    return compose(pose, np.column_stack([points, np.zeros(len(points))]))[:, :2]


def _cost(field: LikelihoodField, points: np.ndarray, pose: np.ndarray, inlier_m: float) -> float:
    w = _world(points, pose)
    d = np.minimum(field.at(w[:, 0], w[:, 1]), inlier_m)  # clutter costs the same anywhere
    return float(np.sum(d ** 2))


def _step(field: LikelihoodField, points: np.ndarray, pose: np.ndarray,
          inlier_m: float) -> np.ndarray | None:
    w = _world(points, pose)
    d = field.at(w[:, 0], w[:, 1])
    inlier = d < inlier_m
    if inlier.sum() < 3:
        return None
    gx, gy = field.gradient_at(w[inlier, 0], w[inlier, 1])
    c, s = np.cos(pose[2]), np.sin(pose[2])
    bx, by = points[inlier, 0], points[inlier, 1]
    jacobian = np.column_stack([gx, gy, gx * (-s * bx - c * by) + gy * (c * bx - s * by)])
    normal = jacobian.T @ jacobian + DAMPING * np.eye(3)
    return -np.linalg.solve(normal, jacobian.T @ d[inlier])
