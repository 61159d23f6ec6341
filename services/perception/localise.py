"""A detection's box and the depth image to a fruit's centre in the camera's optical frame.

Only the box's core counts (its inscribed ellipse, shrunk), so the box's corners, which show
leaves and background, mostly fall away. Of the depths left, the densest band is the fruit: a
sphere's visible cap is at most its radius deep, and a fruit that fills the box at depth z has
radius z tan(half the box's angle), so the band starting at z is that deep (and a quarter more,
widened for the sensor's noise at z). A leaf in front, the canopy behind, or another fruit in
front of part of the box lies outside it: a band a fruit's diameter deep took in a fruit 9 cm in
front of the one boxed and put the centre between the two. Those pixels are back-projected
through the calibrated lens (undistorted rays) and a sphere of the box's radius is fitted to
them, so the estimate is the fruit's centre, not its near surface, even when a leaf hides part
of it. The fit compares depths along each pixel's ray, where the sensor's noise lies (a D435i's
grows with z^2): fitting distances to the centre instead lets that noise push the sphere away,
by 15 mm at 1.5 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

CORE_SHARE = 0.8  # of the box's half-sizes
MIN_POINTS = 8
MAX_FIT_POINTS = 400
RADIUS_M = (0.02, 0.08)  # what a fruit's radius may be; outside it the box is not one fruit
BAND_DEPTH_SHARE = 1.25  # of the radius: how deep a fruit's depths lie (polygons, a tilted box)


@dataclass(frozen=True)
class Fruit3D:
    centre: np.ndarray  # in the optical frame, m
    radius_m: float
    points: int  # depth pixels the fit used
    sigma_m: float  # the estimate's 1-sigma uncertainty (from the depth noise)


class Rays:
    """Every pixel's undistorted ray (x/z, y/z) through the calibrated lens, computed once."""

    def __init__(self, camera_matrix: np.ndarray, distortion: np.ndarray, width: int,
                 height: int) -> None:
        u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
        pixels = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
        normal = cv2.undistortPoints(pixels, camera_matrix, np.asarray(distortion, float))
        self.xy = normal.reshape(height, width, 2)
        self.focal = float(camera_matrix[0, 0] + camera_matrix[1, 1]) / 2
        self.width, self.height = width, height


def localise(box: tuple[float, float, float, float], depth_m: np.ndarray, rays: Rays,
             noise_per_m2: float = 0.01) -> Fruit3D | None:
    """The fruit in `box` (x0, y0, x1, y1 pixel edges), or None when its depth says it is not
    one (too few pixels, or a size no fruit has)."""
    core = _core_rays(box, depth_m, rays)
    if core is None:
        return None
    ray_xy, z = core
    # the silhouette's half-angle at the near surface's distance: a little small for a true
    # sphere (6 % at 0.6 m), but about right for the simulator's polygon spheres, whose outline
    # lies inside the true one (measured: 3.8 mm median error against 7.3 mm at the centre's)
    tan_angle = max(box[2] - box[0], box[3] - box[1]) / 2 / rays.focal
    band = _densest_band(z, tan_angle, noise_per_m2)
    ray_xy, z = ray_xy[band], z[band]
    if len(z) < MIN_POINTS:
        return None
    surface = float(np.median(z))
    radius = surface * tan_angle
    if not RADIUS_M[0] <= radius <= RADIUS_M[1]:
        return None
    centre = _fit_centre(ray_xy, z, radius)
    sigma = noise_per_m2 * surface ** 2 / np.sqrt(len(z)) + 0.002
    return Fruit3D(centre, radius, len(z), float(sigma))


def _core_rays(box, depth_m: np.ndarray, rays: Rays) -> tuple[np.ndarray, np.ndarray] | None:
    """The rays (x/z, y/z) and depths of the box's core pixels that have depth."""
    x0, y0, x1, y1 = box
    cols = np.arange(max(0, int(np.floor(x0))), min(rays.width, int(np.ceil(x1))))
    rows = np.arange(max(0, int(np.floor(y0))), min(rays.height, int(np.ceil(y1))))
    if len(cols) == 0 or len(rows) == 0:
        return None
    u, v = np.meshgrid(cols + 0.5, rows + 0.5)
    a, b = (x1 - x0) / 2 * CORE_SHARE, (y1 - y0) / 2 * CORE_SHARE
    core = ((u - (x0 + x1) / 2) / a) ** 2 + ((v - (y0 + y1) / 2) / b) ** 2 <= 1.0
    z = depth_m[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    keep = core & (z > 0)
    if keep.sum() < MIN_POINTS:
        return None
    return rays.xy[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1][keep], z[keep]


def _densest_band(z: np.ndarray, tan_angle: float, noise_per_m2: float) -> np.ndarray:
    """Mask of the depths in the window holding most of them, a window starting at depth s
    being as deep as the cap of the fruit the box would show there."""
    order = np.sort(z)
    widths = (BAND_DEPTH_SHARE * np.minimum(order * tan_angle, RADIUS_M[1])
              + 3 * noise_per_m2 * order ** 2)
    counts = np.searchsorted(order, order + widths, side="right") - np.arange(len(order))
    best = int(np.argmax(counts))
    return (z >= order[best]) & (z <= order[best] + widths[best])


def _fit_centre(ray_xy: np.ndarray, z: np.ndarray, radius: float) -> np.ndarray:
    """The centre of a sphere of `radius` whose near surface best explains the depths seen
    along the rays, robust to stray pixels."""
    if len(z) > MAX_FIT_POINTS:  # evenly spaced, so the fit stays deterministic
        pick = np.linspace(0, len(z) - 1, MAX_FIT_POINTS).astype(int)
        ray_xy, z = ray_xy[pick], z[pick]
    a = np.column_stack([ray_xy, np.ones(len(z))])  # rays scaled to z = 1
    aa = np.einsum("ij,ij->i", a, a)
    mean = a.mean(axis=0) * np.median(z)
    start = mean + radius * mean / np.linalg.norm(mean)  # behind the cap, along the ray

    def residual(c: np.ndarray) -> np.ndarray:
        ac = a @ c
        # ray t*a meets the sphere where aa t^2 - 2 ac t + |c|^2 - r^2 = 0; the near root
        disc = ac ** 2 - aa * (c @ c - radius ** 2)
        near = (ac - np.sqrt(np.maximum(disc, 0.0))) / aa
        # a ray that misses the sphere is charged its distance from it
        miss = np.sqrt(np.maximum(-disc, 0.0)) / aa
        return z - near + np.sign(z - near) * miss

    fit = least_squares(residual, start, loss="soft_l1", f_scale=0.02, x_scale=0.01)
    # a fit that wandered off the cap found no sphere: the ray estimate is the safer one
    return fit.x if np.linalg.norm(fit.x - start) < 2 * radius else start
