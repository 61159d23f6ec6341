"""The eye-in-hand RGB-D camera: OpenGL matrices from pinhole intrinsics, rendering, encoding.

PyBullet renders like OpenGL: the camera looks down its -z axis with y up, and the projection maps
to normalised device coordinates with y up. Our optical frame looks down +z with y down (REP 103),
so the OpenGL camera is the optical frame turned half a turn about its x axis. With that, a point
(X, Y, Z) in the optical frame lands on pixel (fx X / Z + cx, fy Y / Z + cy), row 0 at the top,
in OpenCV's convention (pixel i spans [i - 0.5, i + 0.5]).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.transform import Rotation

from services.sim.appearance import Light
from services.sim.config import CameraConfig

_OPTICAL_TO_GL = np.diag([1.0, -1.0, -1.0])
# Measured: TinyRenderer puts columns where OpenCV's convention says, but rows one pixel higher;
# the projection's principal point moves down by as much to put them back.
_TINY_RENDERER_ROW_OFFSET = 1.0


def view_matrix(position: np.ndarray, quaternion_xyzw: np.ndarray) -> list[float]:
    """World-to-OpenGL-camera, column-major as PyBullet takes it."""
    rotation = Rotation.from_quat(quaternion_xyzw).as_matrix() @ _OPTICAL_TO_GL
    world_to_camera = np.eye(4)
    world_to_camera[:3, :3] = rotation.T
    world_to_camera[:3, 3] = -rotation.T @ np.asarray(position, float)
    return world_to_camera.T.flatten().tolist()


def projection_matrix(config: CameraConfig) -> list[float]:
    """The OpenGL projection equivalent to the pinhole intrinsics, column-major."""
    w, h, n, f = config.width, config.height, config.near_m, config.far_m
    cy = config.cy + _TINY_RENDERER_ROW_OFFSET
    projection = np.array([
        [2 * config.fx / w, 0.0, 1 - 2 * config.cx / w, 0.0],
        [0.0, 2 * config.fy / h, 2 * cy / h - 1, 0.0],
        [0.0, 0.0, -(f + n) / (f - n), -2 * f * n / (f - n)],
        [0.0, 0.0, -1.0, 0.0],
    ])
    return projection.T.flatten().tolist()


def metric_depth(zbuffer: np.ndarray, config: CameraConfig) -> np.ndarray:
    """Depth along the optical axis (m) from the [0, 1] z-buffer; 0 where out of range."""
    n, f = config.near_m, config.far_m
    depth = f * n / (f - (f - n) * zbuffer)
    # float32 z-buffer: the far plane reads just under 1, so compare depth, not the buffer
    depth[(depth >= 0.999 * f) | (depth < config.min_depth_m)] = 0.0
    return depth


@dataclass(frozen=True)
class Capture:
    rgb: np.ndarray  # height x width x 3, uint8
    depth_m: np.ndarray  # height x width, float
    bodies: np.ndarray | None = None  # height x width, the body seen (-1: none): labels only


def render(client: BulletClient, config: CameraConfig, position: np.ndarray,
           quaternion_xyzw: np.ndarray, light: Light | None = None,
           segmentation: bool = False) -> Capture:
    lighting = {} if light is None else {
        "lightDirection": list(light.direction), "lightColor": list(light.colour),
        "lightAmbientCoeff": light.ambient, "lightDiffuseCoeff": light.diffuse,
        "lightSpecularCoeff": light.specular}
    flags = 0 if segmentation else pybullet.ER_NO_SEGMENTATION_MASK
    _, _, rgba, zbuffer, seen = client.getCameraImage(
        config.width, config.height, viewMatrix=view_matrix(position, quaternion_xyzw),
        projectionMatrix=projection_matrix(config), renderer=pybullet.ER_TINY_RENDERER,
        shadow=0, flags=flags, **lighting)
    rgba = np.asarray(rgba, dtype=np.uint8).reshape(config.height, config.width, 4)
    zbuffer = np.asarray(zbuffer, dtype=float).reshape(config.height, config.width)
    bodies = (np.asarray(seen, dtype=np.int32).reshape(config.height, config.width)
              if segmentation else None)
    return Capture(rgb=rgba[:, :, :3].copy(), depth_m=metric_depth(zbuffer, config),
                   bodies=bodies)
