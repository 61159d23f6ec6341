"""Labelled views of generated orchards, for training the fruit detector and scoring it.

Each view is rendered by the simulator's own camera (true intrinsics, lens distortion, the
world's looks) with a segmentation mask, which labels it: a fruit counts where enough of it shows
(`LabelRule`); one too hidden to ask a detector for is kept as an *ignore* region, so finding it
is neither rewarded nor punished. Masks and fruit positions are ground truth: they are written
here, for datasets and evaluation, and never reach the fleet.

Views are where the wrist camera looks while harvesting: from the lane side of a tree, 0.4-2 m
from a point of its canopy, turned and tilted somewhat, never from inside the foliage.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from schemas.world import Tree, World
from services.sim.config import CameraConfig, SimConfig
from services.sim.frames import Transform
from services.sim.simulator import Simulator
from services.sim.wind import WindLevel
from services.sim.worldgen import generate_world

JPEG_QUALITY = 90  # as the simulator's camera sends its frames


@dataclass(frozen=True)
class LabelRule:
    """A fruit is labelled when at least `min_pixels` of it show and at least `min_visible` of
    its unoccluded disc; any fruit showing less is an ignore region."""

    min_pixels: int = 25
    min_visible: float = 0.25


@dataclass(frozen=True)
class FruitLabel:
    fruit_id: str
    box: tuple[float, float, float, float]  # x0, y0, x1, y1 in pixels (edges, not centres)
    pixels: int
    visible: float  # share of its unoccluded disc
    ignore: bool
    centre_in_camera: tuple[float, float, float]  # the true centre in the true optical frame
    radius_m: float


@dataclass(frozen=True)
class View:
    rgb: np.ndarray
    depth_m: np.ndarray
    camera_in_map: Transform  # the true optical frame
    labels: list[FruitLabel]


def camera_poses(world: World, count: int, rng: np.random.Generator,
                 distance_m: tuple[float, float] = (0.4, 2.0)) -> list[Transform]:
    """`count` optical frames (z forward, y down) looking at the canopies from the lane side."""
    poses: list[Transform] = []
    while len(poses) < count:
        tree = world.trees[int(rng.integers(len(world.trees)))]
        pose = _pose_at(tree, rng, distance_m)
        if pose is not None:
            poses.append(pose)
    return poses


def _pose_at(tree: Tree, rng: np.random.Generator,
             distance_m: tuple[float, float]) -> Transform | None:
    centre, radii = np.array(tree.canopy.center), np.array(tree.canopy.radii)
    target = centre + rng.uniform(-0.8, 0.8, 3) * radii * (1.0, 0.5, 1.0)
    yaw = np.pi / 2 + rng.uniform(-0.6, 0.6)  # the lane is at -y: look towards +y
    pitch = rng.uniform(-0.5, 0.4)
    forward = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
    position = target - forward * rng.uniform(*distance_m)
    inside = np.sum(((position - centre) / (radii + 0.05)) ** 2) < 1.0
    if inside or not 0.3 <= position[2] <= 2.4:
        return None
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    frame = Rotation.from_matrix(np.column_stack([right, down, forward]))
    roll = Rotation.from_euler("z", rng.uniform(-0.35, 0.35))
    return Transform(position, frame * roll)


def label_view(bodies: np.ndarray, camera_in_map: Transform, fx: float, fy: float,
               fruits: dict[int, tuple[str, np.ndarray, float]],
               rule: LabelRule = LabelRule()) -> list[FruitLabel]:
    """Labels from a mask of body ids: `fruits` maps a fruit's body to (id, centre in map,
    radius)."""
    to_camera = camera_in_map.inverse()
    labels = []
    for body in np.unique(bodies):
        if int(body) not in fruits:
            continue
        fruit_id, centre, radius = fruits[int(body)]
        rows, cols = np.nonzero(bodies == body)
        in_camera = to_camera.apply(centre)
        disc = np.pi * (fx * radius / in_camera[2]) * (fy * radius / in_camera[2])
        visible = float(len(rows) / max(disc, 1e-9))
        box = (float(cols.min()), float(rows.min()), float(cols.max() + 1), float(rows.max() + 1))
        ignore = len(rows) < rule.min_pixels or visible < rule.min_visible
        labels.append(FruitLabel(fruit_id, box, len(rows), min(visible, 1.0), ignore,
                                 tuple(float(v) for v in in_camera), radius))
    return labels


class LabelledWorld:
    """A simulator of one world, rendering labelled views from chosen camera poses."""

    def __init__(self, world: World, sim_seed: int, rule: LabelRule = LabelRule(),
                 camera: CameraConfig | None = None, wind: WindLevel = "none") -> None:
        self.world, self.rule = world, rule
        # the world is passed built; the config's path is only what a service would load
        self.sim = Simulator(world, SimConfig(world=world.name, seed=sim_seed, state_file=None,
                                              camera=camera or CameraConfig(), wind=wind))

    def close(self) -> None:
        self.sim.close()

    def view(self, nominal_optical: Transform, at_s: float = 0.0) -> View:
        """The view at sim time `at_s` (in wind, the fruits are where it has them then)."""
        self.sim.time = at_s
        self.sim.place_bodies()
        fruits = {f.body: (f.fruit.id, f.position.copy(), f.fruit.radius)
                  for f in self.sim.fruits.items.values()}
        light = self.sim.scene.appearance.light if self.sim.scene.appearance else None
        capture, pose = self.sim.lens.render(self.sim.client, nominal_optical, light,
                                             segmentation=True)
        assert capture.bodies is not None
        truth = self.sim.camera_truth
        labels = label_view(capture.bodies, pose, truth.fx, truth.fy, fruits, self.rule)
        return View(capture.rgb, capture.depth_m, pose, labels)


def world_views(seed: int, count: int, rule: LabelRule = LabelRule()) -> Iterator[View]:
    """`count` labelled views of the generated world of `seed` (its camera drawn from the same
    seed), from seeded poses."""
    world = generate_world(seed)
    scene = LabelledWorld(world, sim_seed=seed, rule=rule)
    try:
        for pose in camera_poses(world, count, np.random.default_rng((seed, 0x5EE))):
            yield scene.view(pose)
    finally:
        scene.close()


def write_split(folder: Path, seeds: list[int], views_per_world: int,
                rule: LabelRule = LabelRule()) -> dict:
    """YOLO layout: images/NAME.jpg, labels/NAME.txt (`0 cx cy w h`, normalised) and the ignore
    regions in ignore/NAME.txt, the same format; returns counts."""
    for part in ("images", "labels", "ignore"):
        (folder / part).mkdir(parents=True, exist_ok=True)
    images = boxes = ignored = 0
    for seed in seeds:
        for i, view in enumerate(world_views(seed, views_per_world, rule)):
            name = f"w{seed:05d}_{i:03d}"
            bgr = cv2.cvtColor(view.rgb, cv2.COLOR_RGB2BGR)
            cv2.imwrite(str(folder / "images" / f"{name}.jpg"), bgr,
                        [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            kept = [label for label in view.labels if not label.ignore]
            hidden = [label for label in view.labels if label.ignore]
            for part, labels in (("labels", kept), ("ignore", hidden)):
                (folder / part / f"{name}.txt").write_text(
                    "".join(_yolo_line(label.box, view.rgb.shape) for label in labels))
            images, boxes, ignored = images + 1, boxes + len(kept), ignored + len(hidden)
    return {"images": images, "boxes": boxes, "ignored": ignored, "seeds": seeds}


def _yolo_line(box: tuple[float, float, float, float], shape: tuple[int, ...]) -> str:
    height, width = shape[:2]
    x0, y0, x1, y1 = box
    return (f"0 {(x0 + x1) / 2 / width:.6f} {(y0 + y1) / 2 / height:.6f} "
            f"{(x1 - x0) / width:.6f} {(y1 - y0) / height:.6f}\n")


def write_dataset(out: Path, train_seeds: list[int], val_seeds: list[int],
                  views_per_world: int, rule: LabelRule = LabelRule()) -> dict:
    camera = CameraConfig()
    summary = {"classes": ["fruit"], "width": camera.width, "height": camera.height,
               "views_per_world": views_per_world,
               "label_rule": {"min_pixels": rule.min_pixels, "min_visible": rule.min_visible},
               "train": write_split(out / "train", train_seeds, views_per_world, rule),
               "val": write_split(out / "val", val_seeds, views_per_world, rule)}
    (out / "dataset.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
