"""What base placement takes and gives: fruits in, stations (base pose, fruits, grasps) out."""

from __future__ import annotations

from dataclasses import dataclass, field

from description import BASE_LINK_HEIGHT
from services.harvest.placement.candidates import FruitCandidates
from services.harvest.placement.grouping import Grouping


@dataclass(frozen=True)
class FruitTarget:
    id: str
    position: tuple[float, float, float]
    tree_id: str | None = None


@dataclass
class Station:
    base: tuple[float, float, float]  # base_link x, y, yaw in the world
    fruit_ids: list[str]
    grasp_joints: dict[str, list[float]]
    score: float  # mean CRS of its fruits (KD-tree lookup at the tcp pose)

    def to_json(self) -> dict:
        x, y, yaw = self.base
        return {"base": {"x": round(x, 4), "y": round(y, 4), "z": BASE_LINK_HEIGHT,
                         "yaw": round(yaw, 5)},
                "fruit_ids": self.fruit_ids,
                "grasp_joints": {k: [round(float(a), 6) for a in v]
                                 for k, v in self.grasp_joints.items()},
                "score": round(self.score, 4)}


@dataclass
class BasePlan:
    method: str
    stations: list[Station]
    unreachable: list[dict[str, str]]
    drive_length_m: float
    timing_ms: dict[str, float]
    candidates: dict[str, FruitCandidates] = field(default_factory=dict)  # for the pictures
    grouping: Grouping | None = None

    def to_json(self) -> dict:
        return {"method": self.method, "stations": [s.to_json() for s in self.stations],
                "unreachable": self.unreachable, "drive_length_m": round(self.drive_length_m, 3),
                "timing_ms": {k: round(v, 3) for k, v in self.timing_ms.items()}}
