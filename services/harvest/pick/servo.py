"""The closed-loop final approach: position-based visual servoing with the camera in the hand.

The fruit's fused position comes from views 0.5-1.5 m away, where a centimetre of error is
common and more happens (a box that took in a leaf, a fruit that swayed). Before the pick
reaches in, the camera looks again from close by and the grasp follows what it sees.

Where it looks from. The camera sits 7.5 cm beside the gripper and 3 cm behind the tcp, looking
along the approach axis (the URDF's mount), and reads no depth nearer than 0.1 m. At the
pre-grasp, 5 cm short of the fruit, the fruit is out of its view and inside its blind range. So
the servo view stands further back: the camera's optical centre on the approach line through the
estimate, 0.35 m short of it (`standoffs_m`), where a fruit's disc is ~140 px across. Nearer,
the detector (trained on views from 0.5-1.5 m) scores a fruit lower: measured on world 22,
0.46-0.61 at 0.28 m against 0.55-0.77 at 0.35 m, centres within 1.0-1.2 cm at either. Where the
first image shows no fruit near the estimate, it looks again from 0.45 m before giving up.

The law, k = 0, 1, ... (link0 coordinates; p the estimate, z_k the fruit located in image k):

    p_{k+1} = p_k + (gain / (k + 1)) * (z_k - p_k),   0 < gain <= 1

It is PBVS's v = -lambda_k * e on the target's position error e = p_k - z_k, applied
look-then-move (the camera moves to the servo view of p_{k+1} and looks again), with a gain that
falls as 1 / (k + 1): with gain 1 the first image replaces the far views' estimate and the next
ones average in, so p is the running mean of the close images, the least-squares centre of a
still fruit and the middle of a swaying one's path (a constant gain would chase the sway: on
world 1 in moderate wind, gain 0.8 closed on nothing twice where the blind grasp did once).
The loop ends when a step is smaller than `tolerance_m`, or after `max_images`. z_k is the
located fruit nearest p_k, within `gate_m` (detections down to `min_score`: the estimate is a
strong prior). A box whose ray passes within the gate but whose depth shows no whole fruit (a
leaf between the camera and the fruit, measured on world 21: two of the three fruits servoing
lost) confirms the fruit without measuring it: the loop ends and the grasp goes where the
estimate is. A fruit measured by an earlier image and missed by a later one is grasped where the
images so far put it (the running mean of its close looks). Where no image shows it, from any
standoff, the fruit is lost from view and the pick ends with that reason instead of grasping
blind.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from pydantic import Field, field_validator

from description.kinematics import nominal_camera_in_tcp
from schemas.base import Strict
from services.harvest.arm import ik
from services.harvest.pick.scene import PlanningScene

VIEW_IK_ROUNDS = 4  # the camera's offset turns with the wrist: re-aim this many times
ROLL_STEPS = 8  # wrist rolls tried, pi / 4 apart, the grasp's own first
IK_ITERATIONS = 15


class ServoSettings(Strict):
    enabled: bool = Field(default=True, description="false: grasp where the fused views put "
                                                    "the fruit (no look from close by)")
    standoffs_m: tuple[float, ...] = Field(
        default=(0.35, 0.45), min_length=1, description="Camera to fruit centre at the servo "
        "view; where the first image shows no fruit near the estimate, the next standoffs are "
        "looked from before the fruit counts as lost")
    min_score: float = Field(default=0.25, gt=0, lt=1, description="The close look's detection "
                             "threshold: the estimate is a strong prior and the gate keeps "
                             "other fruits out")
    gain: float = Field(default=1.0, gt=0, le=1, description="Share of the measured error "
                                                             "the first image corrects; image k "
                                                             "corrects gain / (k + 1) of it")
    tolerance_m: float = Field(default=0.004, gt=0, description="A step smaller than this "
                                                                "ends the loop")
    max_images: int = Field(default=3, ge=1, le=10)
    gate_m: float = Field(default=0.06, gt=0, description="A located fruit farther than this "
                                                          "from the estimate is another fruit")

    @field_validator("standoffs_m")
    @classmethod
    def _in_depth_range(cls, standoffs: tuple[float, ...]) -> tuple[float, ...]:
        if not all(0.15 <= d <= 0.8 for d in standoffs):
            raise ValueError("servo standoffs must be 0.15-0.8 m (the camera reads no depth "
                             "nearer than 0.1 m, and the look is meant to be close)")
        return standoffs


@dataclass(frozen=True)
class Sighting:
    """What one image showed, in link0 (the arm's base): the fruits it localised, and the
    bearings (unit rays from `camera`) of boxes whose depth showed no whole fruit."""

    fruits: list[np.ndarray]
    bearings: list[np.ndarray]
    camera: np.ndarray


class Eye(Protocol):
    def locate(self) -> Sighting:
        """One new image from where the camera is."""


@dataclass
class ServoResult:
    estimate: np.ndarray  # link0
    images: int = 0
    steps_m: list[float] = field(default_factory=list)  # |correction| of each image
    lost: bool = False
    occluded: bool = False  # seen where expected, its depth hidden: the estimate stands

    @property
    def correction_m(self) -> float:
        return float(sum(self.steps_m))


def servo_step(estimate: np.ndarray, measured: np.ndarray, gain: float, k: int) -> np.ndarray:
    """The control law: after image k (from 0) the estimate moves by gain / (k + 1) of the
    error that image measured."""
    return estimate + gain / (k + 1) * (measured - estimate)


def nearest_within(points: list[np.ndarray], estimate: np.ndarray, gate_m: float
                   ) -> np.ndarray | None:
    if not points:
        return None
    distances = [float(np.linalg.norm(p - estimate)) for p in points]
    best = int(np.argmin(distances))
    return points[best] if distances[best] <= gate_m else None


def bearing_through(bearings: list[np.ndarray], camera: np.ndarray, estimate: np.ndarray,
                    gate_m: float) -> bool:
    """Whether a box's ray passes within `gate_m` of the estimate, in front of the camera."""
    for ray in bearings:
        along = float((estimate - camera) @ ray)
        if along > 0 and np.linalg.norm(estimate - camera - along * ray) <= gate_m:
            return True
    return False


def servo_view(scene: PlanningScene, fruit: np.ndarray, approach: np.ndarray,
               near: np.ndarray, standoff_m: float) -> np.ndarray | None:
    """Joints that put the camera's optical centre `standoff_m` short of `fruit` on the approach
    line, looking along it (the tool's approach axis is the camera's); the wrist roll nearest
    `near`'s first; None where no roll gives valid joints."""
    kinematics = scene.kinematics
    mount = nominal_camera_in_tcp()[:3, 3]
    # the optical centre is tcp + R mount, and R's z is the approach: along it, mount[2]
    tcp_on_axis = fruit - (standoff_m + mount[2]) * approach
    turns = near[5] + (math.pi / 4) * np.array([0, 1, -1, 2, -2, 3, -3, 4])[:ROLL_STEPS]
    turns = turns[np.abs(turns) <= kinematics.upper[5]]
    # the nearest roll alone (it mostly serves), then the others at once: a solve's cost is
    # mostly per call, and rows are independent
    for rolls in (turns[:1], turns[1:]):
        if not len(rolls):
            continue
        q = np.repeat(np.asarray(near, float)[None], len(rolls), 0)
        q[:, 5] = rolls
        target = np.repeat(tcp_on_axis[None], len(q), 0)
        axes = np.repeat(approach[None], len(q), 0)
        for _ in range(VIEW_IK_ROUNDS):
            rotation = kinematics.frames(q).tool_rotation
            side = np.einsum("ijn,j->ni", rotation[:, :2], mount[:2])  # turns with the roll
            solved = ik.solve(kinematics, q, target - side, axes, IK_ITERATIONS)
            q = solved.q
        found = next((row for row, ok in zip(q, solved.converged, strict=True)
                      if ok and scene.valid(row)), None)
        if found is not None:
            return found
    return None


class Servo:
    def __init__(self, settings: ServoSettings, scene: PlanningScene) -> None:
        self.settings, self.scene = settings, scene

    def run(self, eye: Eye, estimate: np.ndarray, approach: np.ndarray, near: np.ndarray,
            go_to: Callable[[np.ndarray], object]) -> ServoResult | None:
        """Look from the servo view of the estimate and correct it until it holds still; None
        where no servo view can be reached (the pick then goes on from the fused estimate).
        `go_to(joints)` moves the arm there."""
        s = self.settings
        result = ServoResult(np.array(estimate, float))
        standoffs = list(s.standoffs_m)
        while result.images < s.max_images:
            joints = servo_view(self.scene, result.estimate, approach, near, standoffs[0])
            if joints is None:
                if result.images:
                    return result
                standoffs.pop(0)
                if not standoffs:
                    return None
                continue
            go_to(joints)
            near = joints
            seen = eye.locate()
            measured = nearest_within(seen.fruits, result.estimate, s.gate_m)
            result.images += 1
            if measured is None and bearing_through(seen.bearings, seen.camera,
                                                     result.estimate, s.gate_m):
                result.occluded = True  # it is there, behind a leaf: grasp where it was put
                return result
            if measured is None and result.steps_m:
                # measured from close by already: that estimate beats any the far views gave,
                # and a miss now is the fruit swinging out of a view centred on it or scoring
                # under the threshold, not a fruit gone; looking from farther back costs a
                # move and an image to find what the last image already placed
                return result
            if measured is None:
                if len(standoffs) == 1:
                    result.lost = True
                    return result
                standoffs.pop(0)  # not seen from here: look from farther back first
                continue
            standoffs = standoffs[:1]  # it was seen from here: stay at this standoff
            corrected = servo_step(result.estimate, measured, s.gain, len(result.steps_m))
            result.steps_m.append(float(np.linalg.norm(corrected - result.estimate)))
            result.estimate = corrected
            if result.steps_m[-1] < s.tolerance_m:
                break
        return result
