"""The localiser on the fabric: the base's estimated pose at odometry rate, corrected by the
lidar at scan rate.

Each odometry message is answered at once, on Zenoh's thread, with the latest correction
(`map -> odom`) composed with its pose, stamped with its sim time: navigation's lockstep with the
simulator waits for that estimate, so nothing slow happens there. Scans are only stored (the
newest replaces any not yet used); the service's own thread runs the particle filter on the
newest once the odometry around its time has come, and swaps in the new correction.
"""

from __future__ import annotations

import logging
import threading

import numpy as np

import description
from fabric.node import Node
from schemas.base import Time
from schemas.geometry import FrameTransform, Pose2D, Quaternion, Vector3
from schemas.sim import BaseState, FrameTransforms, LaserScan, Odometry
from schemas.world import load_world
from services.localise.config import LocaliseConfig
from services.localise.field import LikelihoodField
from services.localise.odometry import OdometryTrack
from services.localise.particles import Estimate, ParticleFilter, compose, relative, wrap
from services.localise.registration import register
from worldmap.grid import scan_points

log = logging.getLogger(__name__)
MAP, ODOM = "map", "odom"
MIN_SPREAD_M, MIN_SPREAD_RAD = 0.02, 0.01  # a first cloud never narrower: the start is surveyed
SCAN_WAIT_S = 0.1  # wall seconds the filter's thread sleeps when no scan came
# a still base's estimate has settled once a scan moves it less than this (and its cloud is
# narrow): the fit has stopped improving, and further scans of the same view only add jitter
SETTLED_STEP_M, SETTLED_STEP_RAD = 0.002, 0.002


def initial_estimate(start: Pose2D, error_m: float, error_rad: float,
                     rng: np.random.Generator) -> np.ndarray:
    """The world's start, off by `error_m` in a seeded direction and `error_rad` either way:
    the estimate a person gives a robot put down by hand."""
    heading = rng.uniform(-np.pi, np.pi)
    sign = 1.0 if rng.random() < 0.5 else -1.0
    return np.array([start.x + error_m * np.cos(heading), start.y + error_m * np.sin(heading),
                     start.yaw + sign * error_rad])


def laser_mount() -> np.ndarray:
    """The laser's planar pose in base_link, from the URDF."""
    for joint in description.urdf_joints().values():
        if joint.parent == description.BASE_FRAME and joint.child == description.LIDAR_FRAME:
            return np.array([joint.xyz[0], joint.xyz[1], joint.rpy[2]])
    raise ValueError(f"the URDF has no fixed joint {description.BASE_FRAME} -> "
                     f"{description.LIDAR_FRAME}")


def inverse(pose: np.ndarray) -> np.ndarray:
    return relative(pose, np.zeros(3))


class LocaliseService:
    def __init__(self, node: Node, config: LocaliseConfig) -> None:
        self._node, self._config = node, config
        world = load_world(config.world)
        lidar = config.lidar
        field = LikelihoodField.of_world(world, lidar.field_resolution_m, lidar.max_distance_m)
        rng = np.random.default_rng(config.seed)
        start = initial_estimate(world.robot_start, config.initial_error_m,
                                 config.initial_error_rad, rng)
        self._field = field
        self._filter = ParticleFilter(field, lidar, config.motion, rng)
        self._spread = np.array([max(config.initial_error_m, MIN_SPREAD_M)] * 2
                                + [max(config.initial_error_rad, MIN_SPREAD_RAD)])
        self._jitter = np.array([config.jitter_m, config.jitter_m, config.jitter_rad])
        self._mount = laser_mount()
        # odom starts at the base's start: map -> odom is the start pose until corrected
        self._correction, self._covariance = start, np.diag(self._spread ** 2)
        self._filtered_at: np.ndarray | None = None  # odom pose of the filter's last update
        self._last: Estimate | None = None  # the filter's last estimate
        self._settled = False
        self._track = OdometryTrack(config.odometry_history)
        self._lock = threading.Lock()  # the correction, the track and the pending scan
        self._wake = threading.Event()
        self._scan: LaserScan | None = None
        log.info("initial estimate (%.3f, %.3f, %.3f rad), %d particles", *start,
                 config.particles)
        self._subscriptions = [node.subscribe(node.keys.odom, Odometry, self._on_odom),
                               node.subscribe(node.keys.scan, LaserScan, self._on_scan)]

    def run(self) -> None:
        self._node.announce()
        while not self._node.shutdown.is_set():
            self._wake.wait(SCAN_WAIT_S)
            self._wake.clear()
            self._filter_pending()

    # --- odometry rate, on Zenoh's thread
    def _on_odom(self, message: Odometry) -> None:
        pose = np.array([message.pose.x, message.pose.y, message.pose.yaw])
        with self._lock:
            if not self._track.put(message.sim_time, pose):
                log.warning("odometry's time went back to %.2f s: a restarted simulator",
                            message.sim_time)
                self._filtered_at = None
            correction, covariance = self._correction, self._covariance
        x, y, yaw = compose(correction, pose)
        self._node.publish(self._node.keys.base_state, BaseState, sim_time=message.sim_time,
                           pose=Pose2D(x=x, y=y, yaw=yaw), velocity=message.twist,
                           covariance=covariance.ravel().tolist())
        if self._scan is not None:
            self._wake.set()

    def _on_scan(self, message: LaserScan) -> None:
        with self._lock:
            self._scan = message  # a scan not yet used is stale now
        self._wake.set()

    # --- scan rate, on the service's thread
    def _filter_pending(self) -> None:
        with self._lock:
            scan = self._scan
            if scan is None:
                return
            odom = self._track.at(scan.sim_time)
            newest = self._track.newest
            if odom is None and newest is not None and newest < scan.sim_time:
                return  # the odometry around it is still to come
            self._scan = None
        if odom is None:
            log.debug("dropped a scan at %.2f s: no odometry kept around it", scan.sim_time)
            return
        try:
            estimate = self._filter_scan(scan, odom)
        except ValueError as exc:  # a malformed scan: the next one may do
            log.warning("dropped the scan at %.2f s: %s", scan.sim_time, exc)
            return
        if estimate is None:
            return
        with self._lock:
            self._correction = compose(estimate.pose, inverse(odom))
            self._covariance = estimate.covariance
        self._publish_tf(self._correction)

    def _filter_scan(self, scan: LaserScan, odom: np.ndarray) -> Estimate | None:
        """The filter's estimate with this scan; None where the base stood still since the last
        one and the estimate had settled: it then holds (AMCL's update_min_d), so what a stop's
        pictures and picks are placed by does not jitter with each scan."""
        pf = self._filter
        if self._filtered_at is None:
            pf.initialise(compose(self._correction, odom), self._spread, self._config.particles)
            self._settled = False
        else:
            motion = relative(self._filtered_at, odom)
            if not motion.any() and self._settled:
                return None
            pf.predict(motion)
        self._filtered_at = odom
        estimate = self._corrected(scan)
        if self._last is not None:
            step = relative(self._last.pose, estimate.pose)
            self._settled = bool(self._spread_of(estimate) < self._config.settled_m
                                 and np.hypot(step[0], step[1]) < SETTLED_STEP_M
                                 and abs(step[2]) < SETTLED_STEP_RAD)
        self._last = estimate
        return estimate

    def _corrected(self, scan: LaserScan) -> Estimate:
        """The scan's update of the predicted cloud, registered once narrow, then resampled."""
        pf = self._filter
        points = self._returns(scan)
        pf.update(points, self._mount)
        estimate = pf.estimate()
        if self._spread_of(estimate) < self._config.register_below_m and len(points):
            estimate = self._registered(estimate, points)
        if pf.effective_count() < self._config.resample_share * len(pf.weights):
            pf.resample(self._jitter)
        return estimate

    def _returns(self, scan: LaserScan) -> np.ndarray:
        """Up to `max_beams` of the scan's returns, evenly spread, (x, y) in the laser's frame."""
        x, y = scan_points(scan, Pose2D(x=0.0, y=0.0, yaw=0.0))
        if len(x) != len(y):
            raise ValueError("ranges and angles do not pair up")
        keep = np.unique(np.linspace(0, len(x) - 1, min(len(x), self._config.lidar.max_beams))
                         .astype(int)) if len(x) else np.zeros(0, int)
        return np.column_stack([x[keep], y[keep]])

    def _registered(self, estimate: Estimate, points: np.ndarray) -> Estimate:
        """The estimate refined by registration, the cloud moved with it."""
        in_base = compose(self._mount, np.column_stack([points, np.zeros(len(points))]))
        pose = register(self._field, in_base[:, :2], estimate.pose, self._config.lidar.inlier_m)
        delta = pose - estimate.pose
        delta[2] = wrap(delta[2])
        self._filter.shift(delta)
        return Estimate(pose, estimate.covariance)

    @staticmethod
    def _spread_of(estimate: Estimate) -> float:
        """The cloud's position spread, 1 sigma along its widest axis."""
        return float(np.sqrt(np.linalg.eigvalsh(estimate.covariance[:2, :2]).max()))

    def _publish_tf(self, correction: np.ndarray) -> None:
        x, y, yaw = correction
        transform = FrameTransform(timestamp=Time.now(), parent_frame_id=MAP,
                                   child_frame_id=ODOM, translation=Vector3(x=x, y=y, z=0.0),
                                   rotation=Quaternion.from_yaw(yaw))
        self._node.publish(self._node.keys.localise_tf, FrameTransforms, express=False,
                           transforms=[transform])
