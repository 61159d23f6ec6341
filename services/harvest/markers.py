"""What a recording shows of the harvest in Foxglove (foxglove.SceneUpdate in `map`): the tcp's
planned path of each arm motion as it starts, and each attempted fruit, green when harvested and
red when not, with the reason."""

from __future__ import annotations

from typing import Any

import numpy as np

from schemas.base import Time

MAP = "map"
_PATH = {"r": 0.2, "g": 0.6, "b": 1.0, "a": 1.0}
_OUTCOME = {"harvested": {"r": 0.1, "g": 0.9, "b": 0.2, "a": 0.9},
            "failed": {"r": 0.95, "g": 0.1, "b": 0.1, "a": 0.9}}
_WHITE = {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0}
_LEVEL = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_ORIGIN = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": _LEVEL}


def motion(stamp: Time, tcp_path_map: np.ndarray) -> dict[str, Any]:
    """The motion about to play: replaces the last one's line."""
    points = [dict(zip("xyz", (float(v) for v in p), strict=True)) for p in tcp_path_map]
    return {"entities": [{"timestamp": stamp, "frame_id": MAP, "id": "arm/planned_tcp_path",
                          "lines": [{"type": 0, "pose": _ORIGIN, "thickness": 3.0,
                                     "points": points, "color": _PATH}]}]}


def outcome(stamp: Time, fruit_id: str, position_map: np.ndarray, kind: str,
            reason: str) -> dict[str, Any]:
    """One attempted fruit where perception put it; it stays for the rest of the recording."""
    x, y, z = (float(v) for v in position_map)
    pose = {"position": {"x": x, "y": y, "z": z}, "orientation": _LEVEL}
    label = {"position": {"x": x, "y": y, "z": z + 0.08}, "orientation": _LEVEL}
    text = f"{fruit_id} {kind}" + (f": {reason}" if reason else "")
    return {"entities": [{"timestamp": stamp, "frame_id": MAP, "id": f"outcome/{fruit_id}",
                          "spheres": [{"pose": pose, "size": {"x": 0.1, "y": 0.1, "z": 0.1},
                                       "color": _OUTCOME.get(kind, _OUTCOME["failed"])}],
                          "texts": [{"pose": label, "font_size": 12.0, "color": _WHITE,
                                     "text": text}]}]}
