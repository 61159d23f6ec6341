"""The pick's `Eye` over the fabric: perception's locate service (one new image, its fruits
localised on their own), in link0 of the arm on the base where the robot believes it stands."""

from __future__ import annotations

import numpy as np

from fabric.node import Node, RequestError
from schemas.geometry import Vector3
from schemas.perception import LocateQuery, LocateReply
from services.harvest.config import HarvestConfig
from services.harvest.fabric_arm import SIM_LOST
from services.harvest.pick.scene import map_to_arm_base
from services.harvest.pick.sequence import ArmFailed
from services.harvest.pick.servo import Sighting
from services.harvest.robot_state import RobotState


class FabricEye:
    def __init__(self, node: Node, state: RobotState, config: HarvestConfig) -> None:
        self._node, self._state, self._config = node, state, config

    def locate(self) -> Sighting:
        base = self._state.base()
        assert base is not None  # the goal was validated only once a base state had come
        try:
            reply = self._node.request(
                self._node.keys.locate, LocateQuery(min_score=self._config.servo.min_score),
                LocateReply, timeout=self._config.request_timeout_s)
        except RequestError as exc:
            lost = exc.code if exc.code in SIM_LOST else None  # perception restarting
            raise ArmFailed(f"no close look from perception: {exc}", lost) from exc
        camera = _xyz(reply.camera_map)
        points = np.array([_xyz(f.position_map) for f in reply.fruits
                           if f.position_map is not None]).reshape(-1, 3)
        ends = np.array([camera + _xyz(f.bearing_map) for f in reply.fruits
                         if f.position_map is None]).reshape(-1, 3)
        origin = map_to_arm_base(camera[None], base)[0]
        return Sighting(list(map_to_arm_base(points, base)),
                        list(map_to_arm_base(ends, base) - origin), origin)


def _xyz(v: Vector3) -> np.ndarray:
    return np.array([v.x, v.y, v.z])
