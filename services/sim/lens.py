"""The camera as built, not as specified: seeded true intrinsics, lens distortion, depth noise and
mount offset, and the render that shows what such a sensor sees.

The fleet knows the nominal figures (`CameraConfig`: the D435i's typical 640x480 intrinsics, the
URDF's mount, no distortion); the simulator renders with a truth drawn once from its seed and
publishes it on an evaluation key only, so a calibration has something real to find.

Distortion is OpenCV's plumb bob (k1, k2, p1, p2, k3) on normalised coordinates. The image is
rendered through the true pinhole (a little larger than the sensor, so the distorted view has no
empty border), then each sensor pixel takes the colour of the undistorted point it sees: a remap
whose maps are computed once (cv2.undistortPoints on every pixel) and kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.transform import Rotation

from services.sim.appearance import Light
from services.sim.camera import Capture, render
from services.sim.config import CameraConfig
from services.sim.frames import Transform

DISTORTION_MODEL = "plumb_bob"
_RENDER_MARGIN_PX = 2


@dataclass(frozen=True)
class CameraTruth:
    fx: float
    fy: float
    cx: float
    cy: float
    distortion: tuple[float, float, float, float, float]  # k1, k2, p1, p2, k3
    mount: Transform  # the true optical frame in the nominal (URDF) one
    depth_noise_per_m2: float

    @property
    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def distorted(self) -> bool:
        return any(d != 0.0 for d in self.distortion)


def ideal_truth(config: CameraConfig) -> CameraTruth:
    return CameraTruth(config.fx, config.fy, config.cx, config.cy, (0.0,) * 5,
                       Transform(np.zeros(3), Rotation.identity()), 0.0)


def draw_truth(config: CameraConfig, rng: np.random.Generator) -> CameraTruth:
    """The sensor as built: the same generator state draws the same sensor."""
    if config.ideal:
        return ideal_truth(config)
    e = config.intrinsics_error
    fx, fy, cx, cy = (nominal * (1.0 + rng.uniform(-e, e))
                      for nominal in (config.fx, config.fy, config.cx, config.cy))
    # of the size calibrations of the D435i's colour lens and similar small lenses report:
    # a clear radial term, weaker higher orders, tangential terms of a decentred lens
    k1 = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.03, 0.12))
    k2 = float(rng.uniform(-0.08, 0.08))
    p1, p2 = (float(p) for p in rng.uniform(-0.002, 0.002, 2))
    k3 = float(rng.uniform(-0.02, 0.02))
    distortion = (k1, k2, p1, p2, k3) if config.distortion else (0.0,) * 5
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(0.5, 1.0) * config.mount_error_rad
    offset = rng.uniform(-1.0, 1.0, 3) * config.mount_error_m
    mount = Transform(offset, Rotation.from_rotvec(axis * angle))
    return CameraTruth(float(fx), float(fy), float(cx), float(cy), distortion, mount,
                       config.depth_noise_per_m2)


class Lens:
    """Renders what the true sensor sees; the maps are made once."""

    def __init__(self, config: CameraConfig, truth: CameraTruth,
                 noise: np.random.Generator) -> None:
        self.config, self.truth, self._noise = config, truth, noise
        self._maps: tuple[np.ndarray, np.ndarray] | None = None
        pad_x = pad_y = 0
        if truth.distorted:
            map_x, map_y = undistorted_pixels(config.width, config.height, truth)
            pad_x = _RENDER_MARGIN_PX + max(0, math.ceil(max(-map_x.min(),
                                                             map_x.max() - config.width + 1)))
            pad_y = _RENDER_MARGIN_PX + max(0, math.ceil(max(-map_y.min(),
                                                             map_y.max() - config.height + 1)))
            self._maps = cv2.convertMaps((map_x + pad_x).astype(np.float32),
                                         (map_y + pad_y).astype(np.float32), cv2.CV_16SC2)
        self.render_config = config.model_copy(update={
            "width": config.width + 2 * pad_x, "height": config.height + 2 * pad_y,
            "fx": truth.fx, "fy": truth.fy, "cx": truth.cx + pad_x, "cy": truth.cy + pad_y})

    def render(self, client: BulletClient, nominal_optical: Transform, light: Light | None = None,
               segmentation: bool = False) -> tuple[Capture, Transform]:
        """What the camera sees from its nominal optical frame, and its true pose; with
        `segmentation`, which body each pixel shows (for labels, never the fleet)."""
        pose = nominal_optical * self.truth.mount
        capture = render(client, self.render_config, pose.translation, pose.quaternion, light,
                         segmentation)
        rgb, depth, bodies = capture.rgb, capture.depth_m, capture.bodies
        if self._maps is not None:
            m1, m2 = self._maps
            rgb = cv2.remap(rgb, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            depth = cv2.remap(depth.astype(np.float32), m1, m2, cv2.INTER_NEAREST,
                              borderMode=cv2.BORDER_REPLICATE).astype(float)
            if bodies is not None:
                # remap takes no int32; body ids are small, exact in float32
                bodies = cv2.remap(bodies.astype(np.float32), m1, m2, cv2.INTER_NEAREST,
                                   borderMode=cv2.BORDER_REPLICATE).astype(np.int32)
        if self.truth.depth_noise_per_m2 > 0:
            depth = add_depth_noise(depth, self.truth.depth_noise_per_m2, self.config,
                                    self._noise)
        return Capture(rgb=rgb, depth_m=depth, bodies=bodies), pose


def undistorted_pixels(width: int, height: int,
                       truth: CameraTruth) -> tuple[np.ndarray, np.ndarray]:
    """For every sensor pixel, where the true pinhole puts the point it sees (float maps)."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    points = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    k = truth.matrix
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)
    ideal = cv2.undistortPoints(points, k, np.array(truth.distortion), None, None, k, criteria)
    ideal = ideal.reshape(height, width, 2)
    return ideal[:, :, 0], ideal[:, :, 1]


def add_depth_noise(depth_m: np.ndarray, per_m2: float, config: CameraConfig,
                    rng: np.random.Generator) -> np.ndarray:
    """Gaussian noise of sigma per_m2 * z^2 where there is depth; out of range reads 0."""
    valid = depth_m > 0
    noisy = depth_m + rng.standard_normal(depth_m.shape) * per_m2 * depth_m ** 2
    noisy[~valid | (noisy < config.min_depth_m) | (noisy >= config.far_m)] = 0.0
    return noisy
