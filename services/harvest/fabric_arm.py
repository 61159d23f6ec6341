"""The pick's `Arm` over the fabric: the simulator's arm action and gripper, for one harvest goal,
stopped at once when the goal is canceled. (The arm's model, for planning, is `arm/`.)"""

from __future__ import annotations

import threading
import time

import numpy as np

from fabric.action import ActionClient, ClientGoal, GoalRejected
from fabric.node import Node, RequestError
from schemas.action import GoalStatus
from schemas.base import Time
from schemas.failure import FailureCode
from schemas.perception import SceneUpdate
from schemas.sim import ArmTrajectoryGoal, GripperAction, GripperRequest, GripperResponse
from services.harvest import markers
from services.harvest.arm.kinematics import arm_kinematics
from services.harvest.config import HarvestConfig
from services.harvest.pick.scene import arm_base_to_map
from services.harvest.pick.sequence import ArmFailed, Canceled
from services.harvest.pick.timing import TimedPath
from services.harvest.robot_state import RobotState

# what an arm goal or a gripper query ends with while the simulator restarts under it
SIM_LOST = frozenset({FailureCode.SERVER_LOST, FailureCode.SIM_RESTARTED, FailureCode.NO_REPLY,
                      FailureCode.UNKNOWN_GOAL, FailureCode.TIMEOUT})
CANCEL_POLL_S = 0.01  # how often a playing arm motion looks for a cancel of the harvest
PATH_EVERY = 5  # trajectory samples (0.02 s apart) per point of the path shown in a recording


class FabricArm:
    def __init__(self, node: Node, client: ActionClient, state: RobotState,
                 config: HarvestConfig, cancel: threading.Event) -> None:
        self._node, self._client, self._state = node, client, state
        self._config, self._cancel = config, cancel

    def joints(self) -> np.ndarray:
        joints = self._state.joints()
        assert joints is not None  # the goal was validated only once joints had come
        return joints

    def move(self, trajectory: TimedPath) -> float:
        if len(trajectory.times) < 2:
            return 0.0
        self._show(trajectory)
        try:
            handle = self._client.send_goal(ArmTrajectoryGoal(points=trajectory.goal_points()))
        except GoalRejected as exc:
            raise ArmFailed(f"the arm refused the trajectory: {exc}", _restart(exc.code)) from exc
        return self._wait(handle)

    def _show(self, trajectory: TimedPath) -> None:
        """The tcp's path in `map` (a point every PATH_EVERY samples and the end) to the
        recording, before the arm plays it."""
        base = self._state.base()
        if base is None:
            return
        picked = np.unique(np.append(np.arange(0, len(trajectory.times), PATH_EVERY),
                                     len(trajectory.times) - 1))
        tcp, _ = arm_kinematics().tool_pose(trajectory.positions[picked])
        self._node.publish(self._node.keys.harvest_markers, SceneUpdate, **markers.motion(
            Time.now(), arm_base_to_map(tcp, base)))

    def _wait(self, handle: ClientGoal) -> float:
        deadline = time.monotonic() + self._config.arm_timeout_s
        while not handle.wait(CANCEL_POLL_S):
            if self._cancel.is_set():
                handle.cancel()
                handle.wait(2.0)
                raise Canceled()
            if time.monotonic() > deadline:
                handle.cancel()
                raise ArmFailed("the motion did not end in time")
        result = handle.result(timeout=1.0)
        if result.status is not GoalStatus.SUCCEEDED or not result.result.reached:
            raise ArmFailed(result.reason or "the motion did not reach its end",
                            _restart(result.code))
        return result.result.duration_s

    def grasp(self) -> bool:
        return self._grip(GripperAction.GRASP).holding

    def release(self) -> bool:
        return self._grip(GripperAction.RELEASE).ok

    def holding(self) -> bool:
        """Whether the gripper holds something now (it may, after a restart mid-pick)."""
        return self._grip(GripperAction.STATUS).holding

    def _grip(self, action: GripperAction) -> GripperResponse:
        try:
            return self._node.request(self._node.keys.gripper, GripperRequest(action=action),
                                      GripperResponse, timeout=self._config.request_timeout_s)
        except RequestError as exc:
            raise ArmFailed(f"the gripper did not answer: {exc}", _restart(exc.code)) from exc


def _restart(code: FailureCode | None) -> FailureCode | None:
    """The code, where it says the simulator was lost to a restart (else None)."""
    return code if code in SIM_LOST else None
