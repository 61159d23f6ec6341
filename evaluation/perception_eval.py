"""Scoring perception against the simulator's truth: the detector's mAP, precision and recall,
its recall by how much of each fruit shows, its time per frame, and the 3D error of the fruit
centres it localises.

Views are rendered in this process by the robot's own camera (the fleet simulator's seed: the
camera the shipped calibration is for) and sent through JPEG as the simulator sends them. Each
view is localised as the perception service does it: calibrated intrinsics, and the camera pose
through the hand-eye calibration (the nominal optical frame, moved from the URDF's mount onto
the calibrated one). Forward kinematics and the base pose are exact here; in the fleet they are
the joint states and the pose estimate. Truth (boxes from the masks, fruit centres, the true
camera pose) only scores.
"""

from __future__ import annotations

import bisect
import json
import time
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from description.kinematics import nominal_camera_in_tcp
from evaluation.coco import coco_files, coco_map
from evaluation.labelled_views import JPEG_QUALITY, LabelledWorld, View, camera_poses
from schemas.images import decode_jpeg, encode_jpeg
from schemas.world import World
from services.perception.camera_info import CameraInfo
from services.perception.detector.inference import Detection, Detector
from services.perception.fruit_map import FruitMap, Observation
from services.perception.localise import Rays, localise
from services.sim.frames import Transform
from services.sim.wind import WindLevel

ROBOT_SIM_SEED = 0  # the fleet's simulator seed: its camera is the one calibrated
VIEW_INTERVAL_S = 1.0  # sim seconds between views, as a robot's views at a stop are
RANGE_M = (0.5, 2.0)  # fruits this far from the camera count for the 3D errors
MAP_SCORE_FLOOR = 0.001  # mAP ranks every detection down to this score
MATCH_IOU = 0.5
FUSED_MATCH_M = 0.05
# recall is also reported by the share of its disc each fruit shows, in bins between these edges:
# a bin holds its lower edge (0.5 is in 50-75 %), the last its upper one too. The first edge is
# the label rule's: a fruit showing less is an ignore region (labelled_views.LabelRule)
VISIBLE_EDGES = (0.25, 0.5, 0.75, 1.0)


@dataclass
class Scores:
    truth: list[list[tuple[float, ...]]] = field(default_factory=list)  # per image
    visible: list[list[float]] = field(default_factory=list)  # per image, each truth box's
    ignored: list[list[tuple[float, ...]]] = field(default_factory=list)
    detections: list[list[Detection]] = field(default_factory=list)
    detect_ms: list[float] = field(default_factory=list)
    errors_m: list[float] = field(default_factory=list)

    def coco_files(self, width: int, height: int) -> tuple[dict, list[dict]]:
        """COCO ground truth (ignore regions as crowds; each fruit's `visible` share, where
        known) and every detection mAP ranks."""
        ranked = [[d for d in found if d.score >= MAP_SCORE_FLOOR] for found in self.detections]
        truth, results = coco_files(self.truth, self.ignored,
                                    [[d.box for d in found] for found in ranked],
                                    [[d.score for d in found] for found in ranked],
                                    (width, height))
        if self.visible:  # the fruits' annotations come in the order of self.truth
            shares = iter([share for image in self.visible for share in image])
            for annotation in truth["annotations"]:
                if not annotation["iscrowd"]:
                    annotation["visible"] = round(next(shares), 4)
        return truth, results


def evaluate(world: World, views: int, detector: Detector, lens: CameraInfo,
             camera_in_tcp: np.ndarray, service_threshold: float, seed: int = 0,
             wind: WindLevel = "none") -> dict:
    """In wind, the views are VIEW_INTERVAL_S apart and the 3D errors are from where each
    fruit hangs at rest (its sway is part of the error)."""
    scene = LabelledWorld(world, sim_seed=ROBOT_SIM_SEED, wind=wind)
    scores, fused = Scores(), FruitMap()
    rays = Rays(lens.camera_matrix, lens.distortion, lens.width, lens.height)
    correction = np.linalg.inv(nominal_camera_in_tcp()) @ camera_in_tcp
    mount = Transform(correction[:3, 3], Rotation.from_matrix(correction[:3, :3]))
    truth_by_id = {f.id: np.array(f.position) for f in world.fruits}
    try:
        poses = camera_poses(world, views, np.random.default_rng((seed, 0xE7A1)))
        for i, nominal in enumerate(poses):
            view = scene.view(nominal, at_s=i * VIEW_INTERVAL_S)
            _score_view(view, nominal * mount, detector, rays, scores, fused, service_threshold)
    finally:
        scene.close()
    return _summary(scores, fused, truth_by_id, service_threshold, lens)


def _score_view(view: View, camera: Transform, detector: Detector, rays: Rays, scores: Scores,
                fused: FruitMap, threshold: float) -> None:
    rgb = decode_jpeg(encode_jpeg(view.rgb, JPEG_QUALITY))
    started = time.perf_counter()
    detections = detector.detect(rgb)
    scores.detect_ms.append((time.perf_counter() - started) * 1000)
    kept = [label for label in view.labels if not label.ignore]
    scores.truth.append([label.box for label in kept])
    scores.visible.append([label.visible for label in kept])
    scores.ignored.append([label.box for label in view.labels if label.ignore])
    scores.detections.append(detections)
    observations = []
    confident = [d for d in detections if d.score >= threshold]
    for d in confident:
        fruit = localise(d.box, view.depth_m, rays)
        if fruit is None:
            continue
        in_map = camera.apply(fruit.centre)
        observations.append(Observation(in_map, fruit.radius_m, fruit.sigma_m, d.score, d.box))
        label = _best_match(d.box, kept)
        if label is not None and RANGE_M[0] <= label.centre_in_camera[2] <= RANGE_M[1]:
            true_centre = view.camera_in_map.apply(np.array(label.centre_in_camera))
            scores.errors_m.append(float(np.linalg.norm(in_map - true_centre)))
    fused.add(observations)


def _best_match(box, labels):
    ious = [_iou(box, label.box) for label in labels]
    if not ious or max(ious) < MATCH_IOU:
        return None
    return labels[int(np.argmax(ious))]


def _iou(a, b) -> float:
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = w * h
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def precision_recall(scores: Scores, threshold: float) -> tuple[float, float, int, int, int]:
    """At the service's threshold, one to one at IoU 0.5 (greedy by score); a detection on an
    ignore region is neither right nor wrong."""
    found, fp = _matches(scores, threshold)
    tp, total = sum(len(hits) for hits in found), sum(len(truth) for truth in scores.truth)
    precision = tp / (tp + fp) if tp + fp else 1.0
    return precision, (tp / total if total else 1.0), tp, fp, total


def recall_by_visible(scores: Scores, threshold: float,
                      edges: tuple[float, ...] = VISIBLE_EDGES) -> dict[str, dict]:
    """Per bin of visible share ("25-50": ...), its truth boxes, how many of them
    `precision_recall`'s matching found, and that share (None for an empty bin)."""
    found, _ = _matches(scores, threshold)
    bins = list(pairwise(edges))
    fruits, hits = [0] * len(bins), [0] * len(bins)
    for visible, matched in zip(scores.visible, found, strict=True):
        for i, share in enumerate(visible):
            which = _visible_bin(share, edges)
            if which is not None:
                fruits[which] += 1
                hits[which] += i in matched
    return {f"{round(lo * 100)}-{round(hi * 100)}":
            {"fruits": n, "found": k, "recall": round(k / n, 4) if n else None}
            for (lo, hi), n, k in zip(bins, fruits, hits, strict=True)}


def _visible_bin(share: float, edges: tuple[float, ...]) -> int | None:
    """The bin holding `share`: each its lower edge, the last its upper one too."""
    if share == edges[-1]:
        return len(edges) - 2
    which = bisect.bisect_right(edges, share) - 1
    return which if 0 <= which < len(edges) - 1 else None


def _matches(scores: Scores, threshold: float) -> tuple[list[set[int]], int]:
    """Per image, the truth boxes (by index) detections at `threshold` matched, one to one at
    IoU 0.5, greedy by score; and the false positives, less those on ignore regions."""
    found, fp = [], 0
    for truth, ignored, detections in zip(scores.truth, scores.ignored, scores.detections,
                                          strict=True):
        free, hits = list(range(len(truth))), set[int]()
        for d in sorted((d for d in detections if d.score >= threshold), key=lambda d: -d.score):
            ious = [_iou(d.box, truth[i]) for i in free]
            if ious and max(ious) >= MATCH_IOU:
                hits.add(free.pop(int(np.argmax(ious))))
            elif not any(_iou(d.box, box) >= MATCH_IOU for box in ignored):
                fp += 1
        found.append(hits)
    return found, fp


def _fused_errors(fused: FruitMap, truth_by_id: dict[str, np.ndarray]) -> list[float]:
    """Each fused fruit's distance to the nearest true fruit, where one is within reach."""
    truth = np.array(list(truth_by_id.values()))
    errors = []
    for fruit in fused.fruits:
        distance = float(np.min(np.linalg.norm(truth - fruit.position, axis=1)))
        if distance <= FUSED_MATCH_M:
            errors.append(distance)
    return errors


def _summary(scores: Scores, fused: FruitMap, truth_by_id: dict[str, np.ndarray],
             threshold: float, lens: CameraInfo) -> dict:
    truth_file, results = scores.coco_files(lens.width, lens.height)
    map50, map50_95 = coco_map(truth_file, results)
    precision, recall, tp, fp, total = precision_recall(scores, threshold)
    errors, fused_errors = np.array(scores.errors_m), np.array(_fused_errors(fused, truth_by_id))

    def stat(values: np.ndarray, q: float) -> float | None:
        return round(float(np.percentile(values, q)), 4) if len(values) else None

    return {
        "views": len(scores.truth), "fruit_boxes": total,
        "ignored_boxes": sum(len(i) for i in scores.ignored),
        "map50": round(map50, 4), "map50_95": round(map50_95, 4),
        "score_threshold": threshold, "precision": round(precision, 4),
        "recall": round(recall, 4), "true_positives": tp, "false_positives": fp,
        "recall_by_visible": recall_by_visible(scores, threshold),
        "ms_per_frame": round(float(np.median(scores.detect_ms)), 2),
        "localised": len(errors), "loc_error_median_m": stat(errors, 50),
        "loc_error_p95_m": stat(errors, 95),
        "fused_fruits": len(fused.fruits), "fused_matched": len(fused_errors),
        "fused_error_median_m": stat(fused_errors, 50),
        "_coco": (truth_file, results),
    }


def dump(folder: Path, summary: dict) -> None:
    """COCO ground truth and detections, so anyone can score them again."""
    truth_file, results = summary["_coco"]
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "ground_truth.json").write_text(json.dumps(truth_file))
    (folder / "detections.json").write_text(json.dumps(results))
