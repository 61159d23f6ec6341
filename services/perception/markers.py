"""What a recording shows of perception in Foxglove: each detection's box and score over the
image it came from, and every fruit believed in as a sphere in `map`, brighter the surer."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from schemas.base import Time
from schemas.canopy import VoxelState
from services.perception.detector.inference import Detection
from services.perception.fruit_map import TrackedFruit

if TYPE_CHECKING:
    from services.perception.canopy import TreeCanopy

_BOX = {"r": 0.1, "g": 1.0, "b": 0.2, "a": 1.0}
_CLEAR = {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.0}
_LABEL_BACK = {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.6}
_WHITE = {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0}


def image_annotations(stamp: Time, detections: list[Detection]) -> dict[str, Any]:
    """foxglove.ImageAnnotations fields (less our header)."""
    points, texts = [], []
    for d in detections:
        x0, y0, x1, y1 = d.box
        corners = [{"x": x0, "y": y0}, {"x": x1, "y": y0}, {"x": x1, "y": y1},
                   {"x": x0, "y": y1}]
        points.append({"timestamp": stamp, "type": 2, "points": corners, "outline_color": _BOX,
                       "fill_color": _CLEAR, "thickness": 2.0})
        texts.append({"timestamp": stamp, "position": {"x": x0, "y": max(0.0, y0 - 2)},
                      "text": f"{d.score:.2f}", "font_size": 12.0, "text_color": _WHITE,
                      "background_color": _LABEL_BACK})
    return {"points": points, "texts": texts}


def scene_update(stamp: Time, fruits: list[TrackedFruit], frame_id: str) -> dict[str, Any]:
    """foxglove.SceneUpdate fields: every fruit replaces the last update's."""
    entities = []
    for fruit in fruits:
        x, y, z = (float(v) for v in fruit.position)
        pose = {"position": {"x": x, "y": y, "z": z},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
        diameter = 2 * fruit.radius_m
        colour = {"r": 1.0, "g": 0.45, "b": 0.0, "a": 0.3 + 0.7 * fruit.confidence}
        label = {"x": x, "y": y, "z": z + fruit.radius_m + 0.03}
        entities.append({
            "timestamp": stamp, "frame_id": frame_id, "id": fruit.id,
            "spheres": [{"pose": pose, "size": {"x": diameter, "y": diameter, "z": diameter},
                         "color": colour}],
            "texts": [{"pose": {"position": label, "orientation": pose["orientation"]},
                       "font_size": 12.0, "color": _WHITE,
                       "text": f"{fruit.id} {fruit.confidence:.2f} ({fruit.views})"}]})
    return {"deletions": [{"timestamp": stamp, "type": 1}], "entities": entities}


_UNSEEN = {"r": 0.55, "g": 0.2, "b": 0.85, "a": 0.35}
_LEVEL = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}


def unseen_canopy(stamp: Time, records: list[TreeCanopy], frame_id: str) -> dict[str, Any]:
    """foxglove.SceneUpdate fields: each tree's unseen canopy voxels (one entity a tree,
    replacing its last), each vertical run of them one cube as tall as the run: the same volume
    as a cube a voxel, in a tenth of the cubes (a six-tree record was 48,000 cubes, 10 MB and
    seconds of the service's CPU)."""
    entities = []
    for record in records:
        cubes = []
        for centre, height in unseen_columns(record):
            size = {"x": record.voxel_m, "y": record.voxel_m, "z": float(height)}
            cubes.append({"pose": {"position": dict(zip("xyz", (float(v) for v in centre),
                                                        strict=True)), "orientation": _LEVEL},
                          "size": size, "color": _UNSEEN})
        entities.append({"timestamp": stamp, "frame_id": frame_id,
                         "id": f"unseen/{record.tree_id}", "cubes": cubes})
    return {"entities": entities}


def unseen_columns(record: TreeCanopy) -> list[tuple[np.ndarray, float]]:
    """Each vertical run of the record's unseen canopy voxels: its centre (map) and height."""
    unseen = (record.states() == VoxelState.UNSEEN) & record.canopy
    edges = np.diff(np.pad(unseen, ((0, 0), (0, 0), (1, 1))).astype(np.int8), axis=2)
    # in C order, a column's run starts and ends alternate: the n-th start and end pair up
    starts, ends = np.argwhere(edges == 1), np.argwhere(edges == -1)
    middle = starts.astype(float)
    middle[:, 2] = (starts[:, 2] + ends[:, 2] - 1) / 2
    heights = (ends[:, 2] - starts[:, 2]) * record.voxel_m
    centres = record.origin + middle * record.voxel_m
    return list(zip(centres, heights.tolist(), strict=True))


def cleared(stamp: Time) -> dict[str, Any]:
    """foxglove.SceneUpdate fields that delete every entity of the topic."""
    return {"deletions": [{"timestamp": stamp, "type": 1}], "entities": []}
