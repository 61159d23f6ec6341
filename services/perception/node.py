"""The perception service: the fruit service (`perception/fruits`), a queryable.

A query captures an image and its depth from where the camera is, detects fruits, places each
in `map` through the calibrated camera, the joint states and base pose at the image's time, and
fuses it with what earlier queries saw; a deferred query does the detecting and fusing after
its reply, and one that takes no image answers with what is fused. It reads only what a robot
has: camera frames, joint states, the base's pose estimate, its own calibration files; never
the simulator's truth.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from description.kinematics import base_in_map, nominal_camera_in_tcp, tcp_in_base
from fabric.node import Node, Rejected, RequestError
from schemas.base import Time
from schemas.canopy import CanopyQuery, CanopyReport
from schemas.failure import FailureCode
from schemas.images import ImageDecodeError, decode_depth_png, decode_jpeg
from schemas.perception import (
    FruitList,
    FruitQuery,
    ImageAnnotations,
    LocatedFruit,
    LocateQuery,
    LocateReply,
    SceneUpdate,
)
from schemas.sim import BaseState, CameraFrame, CameraRequest, JointState
from services.perception import markers
from services.perception.camera_info import read_camera_info
from services.perception.camera_rays import CameraRays, LensMismatch
from services.perception.canopy import CanopyRecords, CanopySettings, surveyed_trees
from services.perception.config import PerceptionConfig
from services.perception.detector.inference import Detection, Detector
from services.perception.evidence import evidence
from services.perception.fruit_map import FruitMap, Observation, TrackedFruit
from services.perception.localise import Fruit3D, Rays, localise
from services.perception.mount_file import read_mount
from services.perception.states import StateBuffer

log = logging.getLogger(__name__)
MAP = "map"
RETRY_S = 0.05


class PerceptionService:
    def __init__(self, node: Node, config: PerceptionConfig) -> None:
        self._node, self._config = node, config
        self._detector, self._deferred_detector = (
            Detector(config.model, config.score_threshold, config.iou_threshold, threads)
            for threads in (config.threads, config.deferred_threads))
        self._rays = CameraRays(None if config.camera_info is None
                                else read_camera_info(Path(config.camera_info)))
        self._camera_in_tcp = (nominal_camera_in_tcp() if config.hand_eye is None
                               else read_mount(config.hand_eye, config.hand_eye_method))
        self._fruits = FruitMap(config.gate_m, merge_share=config.merge_share)
        self._canopy = CanopyRecords(
            surveyed_trees(config.world), CanopySettings(
                config.canopy_voxel_m, config.canopy_margin_m, config.canopy_pixel_stride,
                config.max_range_m, config.depth_noise_per_m2))
        self._lock = threading.Lock()  # the canopy's queryable runs on a thread of its own
        self._joints: StateBuffer[JointState] = StateBuffer()
        self._bases: StateBuffer[BaseState] = StateBuffer()
        self._subscriptions = [
            node.subscribe(node.keys.joint_states, JointState, self._joints.put),
            node.subscribe(node.keys.base_state, BaseState, self._bases.put)]
        self._deferred: _Image | None = None  # a deferred query's image, fused after its reply
        self._failed: list[str] = []  # why deferred images could not be fused, for the next
        self._last: _Fused | None = None  # the image fused last
        self._service = node.serve(node.keys.fruits, FruitQuery, self._on_query,
                                   after_reply=self._fuse_deferred)
        self._canopy_service = node.serve(node.keys.canopy, CanopyQuery, self._on_canopy)
        self._locate_service = node.serve(node.keys.locate, LocateQuery, self._on_locate)

    def run(self) -> None:
        self._node.announce()
        log.info("perception ready on %s (camera: %s, mount: %s)", self._node.keys.fruits,
                 self._config.camera_info or "nominal", self._config.hand_eye or "URDF")
        self._node.shutdown.wait()

    def _on_query(self, query: FruitQuery) -> FruitList:
        """Queries are answered one at a time, and a deferred one's image is fused (in
        `_fuse_deferred`, right after its reply left) before the next is answered."""
        self._fuse_deferred()  # one whose reply failed to leave: fused now, still in order
        failed, self._failed = self._failed, []
        if failed:
            raise Rejected(f"a deferred image could not be fused: {'; '.join(failed)}")
        if not query.capture:
            if self._last is None:
                raise Rejected("no image has been fused yet")
            return self._reply(query, self._last, time.monotonic())
        started = time.monotonic()
        job = self._take_image(query, started)
        if query.defer:
            self._deferred = job
            return FruitList(header=self._node.header(self._node.keys.fruits),
                             image_stamp=job.frame.header.stamp, sim_time=job.frame.sim_time,
                             detections=0, fruits=[], detect_ms=0.0, pending=True,
                             total_ms=round((time.monotonic() - started) * 1000, 2))
        with self._lock:
            fused = self._fuse(job, self._detector)
        return self._reply(query, fused, started)

    def _confirmed(self) -> list[TrackedFruit]:
        """The fused fruits sure enough to report; the rest are evidence that may grow."""
        return [f for f in self._fruits.fruits if f.confidence >= self._config.score_threshold]

    def _take_image(self, query: FruitQuery, started: float) -> _Image:
        frame = self._capture()
        if frame.depth_png is None:
            raise Rejected("the camera sent no depth")
        camera_in_map, base_from_map = self._camera_in_map(frame)
        return _Image(frame, camera_in_map, base_from_map, query.forget, started)

    def _fuse_deferred(self) -> None:
        """After a reply left: fuse the deferred image, if that query was one; a failure is
        told to the next query."""
        with self._lock:
            job, self._deferred = self._deferred, None
            if job is None:
                return
            try:
                self._fuse(job, self._deferred_detector)
            except Rejected as exc:
                self._failed.append(str(exc))
            except Exception as exc:  # told to the next asker, as a handler's error would be
                log.exception("fusing a deferred image failed")
                self._failed.append(f"internal error: {exc}")

    def _on_canopy(self, query: CanopyQuery) -> CanopyReport:
        """What the depth images have seen of a tree's canopy (or every tree's), the deferred
        image included; shown in the recording as the unseen voxels."""
        self._fuse_deferred()
        with self._lock:
            if query.reset:
                self._canopy.reset()
            if query.tree_id is not None and query.tree_id not in self._canopy.trees:
                raise Rejected(f"no surveyed tree {query.tree_id!r}", FailureCode.BAD_REQUEST)
            ids = [query.tree_id] if query.tree_id is not None else list(self._canopy.trees)
            records = [self._canopy.trees[i] for i in ids]
            trees = [r.message() for r in records]
            # a reset's record is all unseen: the recording is told to clear, not sent it all
            unseen = (markers.cleared(Time.now()) if query.reset
                      else markers.unseen_canopy(Time.now(), records, MAP))
        self._node.publish(self._node.keys.canopy_markers, SceneUpdate, **unseen)
        return CanopyReport(header=self._node.header(self._node.keys.canopy), trees=trees)

    def _on_locate(self, query: LocateQuery) -> LocateReply:
        """The fruits of one new image, each localised from it alone, or where its depth shows
        no whole fruit, its bearing: the fused map and the canopy record are left as they are
        (a look from a few decimetres, for the pick)."""
        self._fuse_deferred()
        job = self._take_image(FruitQuery(), time.monotonic())
        rgb, depth = self._decode(job.frame)
        detected = time.monotonic()
        detections = self._detector.detect(rgb, query.min_score)
        detect_ms = (time.monotonic() - detected) * 1000
        rays, camera = self._lens(job.frame), job.camera_in_map
        fruits = [_located(d, localise(d.box, depth, rays, self._config.depth_noise_per_m2),
                           rays, camera) for d in detections]
        self._publish_detections(job.frame.header.stamp, detections)
        return LocateReply(
            header=self._node.header(self._node.keys.locate),
            image_stamp=job.frame.header.stamp, sim_time=job.frame.sim_time,
            camera_map=_vector(camera[:3, 3]), fruits=fruits, detect_ms=round(detect_ms, 2))

    @staticmethod
    def _decode(frame: CameraFrame) -> tuple[np.ndarray, np.ndarray]:
        try:
            return decode_jpeg(frame.color_jpeg), decode_depth_png(frame.depth_png or "")
        except ImageDecodeError as exc:
            raise Rejected(f"the camera's frame is unreadable: {exc}") from exc

    def _fuse(self, job: _Image, detector: Detector) -> _Fused:
        frame = job.frame
        rgb, depth = self._decode(frame)
        detected = time.monotonic()
        detections = evidence(detector.detect(rgb, min(self._config.evidence_score,
                                                             self._config.score_threshold)),
                              self._config.score_threshold)
        detect_ms = (time.monotonic() - detected) * 1000
        if job.forget:
            self._fruits.forget()
        rays = self._lens(frame)
        seen = {f.id for f in self._fruits.add(
            self._observations(detections, depth, rays, job.camera_in_map))}
        self._canopy.integrate(depth, rays.xy, job.camera_in_map)
        stamp = frame.header.stamp
        self._publish_detections(stamp, detections)
        self._node.publish(self._node.keys.fruit_markers, SceneUpdate,
                           **markers.scene_update(stamp, self._confirmed(), MAP))
        confident = sum(d.score >= self._config.score_threshold for d in detections)
        fused = _Fused(frame, job.base_from_map, seen, confident, detect_ms, job.started)
        self._last = fused
        report = self._reply(FruitQuery(), fused, job.started)
        self._node.publish(self._node.keys.fruit_reports, FruitList,
                           **report.model_dump(exclude={"header"}))
        return fused

    def _reply(self, query: FruitQuery, fused: _Fused, started: float) -> FruitList:
        stamp = fused.frame.header.stamp
        fruits = [f for f in self._confirmed() if f.confidence >= query.min_confidence]
        return FruitList(
            header=self._node.header(self._node.keys.fruits), image_stamp=stamp,
            sim_time=fused.frame.sim_time, detections=fused.detections,
            fruits=[_perceived(f, fused.base_from_map, stamp, f.id in fused.seen)
                    for f in fruits],
            detect_ms=round(fused.detect_ms, 2),
            total_ms=round((time.monotonic() - started) * 1000, 2))

    def _capture(self) -> CameraFrame:
        """A new frame; the simulator's camera renders at most so often (services/sim/capture.py)
        and says so (rate_limited): then ask again a little later, until capture_timeout_s."""
        deadline = time.monotonic() + self._config.capture_timeout_s
        while True:
            try:
                return self._node.request(self._node.keys.camera_capture,
                                          CameraRequest(include_depth=True), CameraFrame,
                                          timeout=self._config.capture_timeout_s)
            except RequestError as exc:
                if exc.code is not FailureCode.RATE_LIMITED or time.monotonic() > deadline:
                    raise Rejected(f"no image: {exc}", exc.code) from exc
            time.sleep(RETRY_S)

    def _camera_in_map(self, frame: CameraFrame) -> tuple[np.ndarray, np.ndarray]:
        """The optical frame in map at the image's time, and map in base_link."""
        skew = self._config.state_skew_s
        joints = self._joints.at(frame.sim_time, skew)
        base = self._bases.at(frame.sim_time, skew)
        if joints is None or base is None:
            missing = "joint states" if joints is None else "base states"
            raise Rejected(f"no {missing} within {skew} s of the image (sim {frame.sim_time:.2f}"
                           " s): is the simulator publishing?")
        base_pose = base_in_map(base.pose)
        camera = base_pose @ tcp_in_base(np.array(joints.position)) @ self._camera_in_tcp
        return camera, np.linalg.inv(base_pose)

    def _lens(self, frame: CameraFrame) -> Rays:
        try:
            return self._rays.of(frame.intrinsics)
        except LensMismatch as exc:
            raise Rejected(str(exc)) from exc

    def _observations(self, detections: list[Detection], depth: np.ndarray, rays: Rays,
                      camera_in_map: np.ndarray) -> list[Observation]:
        found = []
        for d in detections:
            fruit = localise(d.box, depth, rays, self._config.depth_noise_per_m2)
            if fruit is None or fruit.centre[2] > self._config.max_range_m:
                continue
            position = camera_in_map[:3, :3] @ fruit.centre + camera_in_map[:3, 3]
            found.append(Observation(position, fruit.radius_m, fruit.sigma_m, d.score, d.box))
        return found

    def _publish_detections(self, stamp: Time, detections: list[Detection]) -> None:
        self._node.publish(self._node.keys.detections, ImageAnnotations,
                           **markers.image_annotations(stamp, detections))


@dataclass(frozen=True)
class _Image:
    """A captured image placed in map, waiting to be detected and fused."""

    frame: CameraFrame
    camera_in_map: np.ndarray
    base_from_map: np.ndarray
    forget: bool
    started: float  # when its query came (monotonic)


@dataclass(frozen=True)
class _Fused:
    """What fusing an image gave: the replies' image and what it saw."""

    frame: CameraFrame
    base_from_map: np.ndarray
    seen: set[str]
    detections: int
    detect_ms: float
    started: float


def _vector(v: np.ndarray) -> dict:
    return dict(zip("xyz", (float(c) for c in v), strict=True))


def _located(detection: Detection, fruit: Fruit3D | None, rays: Rays,
             camera_in_map: np.ndarray) -> LocatedFruit:
    x0, y0, x1, y1 = detection.box
    row = int(np.clip((y0 + y1) / 2, 0, rays.height - 1))
    col = int(np.clip((x0 + x1) / 2, 0, rays.width - 1))
    ray = np.append(rays.xy[row, col], 1.0)
    bearing = camera_in_map[:3, :3] @ (ray / np.linalg.norm(ray))
    centre = None if fruit is None else camera_in_map[:3, :3] @ fruit.centre + camera_in_map[:3, 3]
    return LocatedFruit(
        position_map=None if centre is None else _vector(centre), bearing_map=_vector(bearing),
        radius_m=None if fruit is None else fruit.radius_m,
        sigma_m=None if fruit is None else fruit.sigma_m,
        box={"x0": x0, "y0": y0, "x1": x1, "y1": y1, "score": detection.score})


def _perceived(fruit: TrackedFruit, base_from_map: np.ndarray, stamp: Time,
               seen_now: bool) -> dict:
    in_base = base_from_map[:3, :3] @ fruit.position + base_from_map[:3, 3]
    box = fruit.box if seen_now else None
    return {
        "id": fruit.id, "radius_m": fruit.radius_m, "confidence": fruit.confidence,
        "views": fruit.views, "image_stamp": stamp,
        "position_base": dict(zip("xyz", (float(v) for v in in_base), strict=True)),
        "position_map": dict(zip("xyz", (float(v) for v in fruit.position), strict=True)),
        "box": None if box is None else {"x0": box[0], "y0": box[1], "x1": box[2], "y1": box[3],
                                         "score": fruit.score},
    }
