"""The perception service's configuration: the detector, the calibrations it trusts, and how
it localises and fuses fruits."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field

import deploy
from schemas.base import Strict
from services.perception.detector.inference import IOU_THRESHOLD, MODEL_PATH

CALIBRATION = Path(deploy.__file__).resolve().parent / "calibration"


class PerceptionConfig(Strict):
    model: str = Field(default=str(MODEL_PATH), description="The detector (ONNX)")
    score_threshold: float = Field(default=0.5, gt=0, lt=1,
                                   description="A fruit is reported once its fused confidence "
                                               "(1 - prod(1 - score) over its views) reaches "
                                               "this: one detection of this score, or several "
                                               "weaker ones")
    evidence_score: float = Field(
        default=0.3, gt=0, lt=1, description="Detections from this score are fused as "
        "evidence (a fruit half behind leaves scores 0.3-0.5 in view after view: measured on "
        "world 21, 0.43, 0.47 and 0.34 from one stop); at or above score_threshold: only "
        "single detections that reach it")
    iou_threshold: float = Field(default=IOU_THRESHOLD, gt=0, lt=1, description="NMS overlap")
    threads: int = Field(default=2, ge=1, le=16,
                         description="ONNX Runtime threads for an image its asker waits for")
    deferred_threads: int = Field(
        default=1, ge=1, le=16, description="ONNX Runtime threads for a deferred image, fused "
        "while the simulator moves the arm to the next view: on two cores one thread leaves the "
        "simulator its core (a second would take turns on it)")
    camera_info: str | None = Field(
        default=str(CALIBRATION / "camera_info.yaml"),
        description="Intrinsics and distortion (ROS camera_info YAML, `orchard calibrate "
                    "camera`); null: the nominal pinhole the camera reports, no distortion")
    hand_eye: str | None = Field(
        default=str(CALIBRATION / "hand_eye.json"),
        description="The camera on the tcp (`orchard calibrate hand-eye --out F.json`); null: "
                    "the URDF's mount")
    hand_eye_method: Literal["tsai", "daniilidis"] = "tsai"
    depth_noise_per_m2: float = Field(
        default=0.01, ge=0, description="The depth sensor's 1-sigma noise over distance squared "
                                        "(a D435i: about 2 % at 2 m)")
    max_range_m: float = Field(default=2.5, gt=0, description="Fruits farther off are left out")
    gate_m: float = Field(default=0.05, gt=0, le=0.5,
                          description="A view's fruit within this of a known one is that fruit")
    merge_share: float = Field(
        default=0.6, ge=0, le=1, description="Two fruits whose centres lie closer than this "
        "share of their radii's sum are one (two real ones cannot interpenetrate; measured: "
        "duplicates 4-4.4 cm from a fruit of 4 cm radius gave second attempts on an empty "
        "branch); 0: never merged")
    world: str | None = Field(default=None, description="The surveyed world: its canopies "
                              "are what the canopy record covers (none without it)")
    canopy_voxel_m: float = Field(default=0.05, ge=0.01, le=0.5, description="The canopy "
                                  "record's voxel side")
    canopy_margin_m: float = Field(default=0.05, ge=0, le=1, description="The record's box "
                                   "and canopy reach this far past the surveyed ellipsoid")
    canopy_pixel_stride: int = Field(default=8, ge=1, le=64, description="Every this many "
                                     "pixels, both ways, is a ray into the record")
    capture_timeout_s: float = Field(default=5.0, gt=0)
    state_skew_s: float = Field(
        default=0.1, gt=0, description="Sim seconds between an image and the joint and base "
                                       "states it is placed with, at most")
