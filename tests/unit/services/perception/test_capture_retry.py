"""The fruit service asks the camera again when, and only when, the camera says rate_limited."""

from __future__ import annotations

import pytest

from fabric.memory import MemoryTransport
from fabric.node import Node, Rejected
from schemas.failure import FailureCode
from schemas.sim import CameraFrame, CameraIntrinsics, CameraRequest
from services.perception.config import PerceptionConfig
from services.perception.node import PerceptionService


class Camera:
    """A camera queryable that refuses its first `refusals` captures with `code`."""

    def __init__(self, node: Node, refusals: int, code: FailureCode | None) -> None:
        self._node, self._refusals, self._code = node, refusals, code
        self.asked = 0
        node.serve(node.keys.camera_capture, CameraRequest, self._on_capture)

    def _on_capture(self, _: CameraRequest) -> CameraFrame:
        self.asked += 1
        if self.asked <= self._refusals:
            raise Rejected("rate limited: ask again in 0.01 s", self._code)
        return CameraFrame(header=self._node.header(self._node.keys.camera_capture),
                           sim_time=1.0, frame_id="camera_color_optical_frame",
                           intrinsics=CameraIntrinsics(width=4, height=4, fx=2.0, fy=2.0, cx=2.0,
                                                       cy=2.0), color_jpeg="")


def perception_and_camera(refusals: int,
                          code: FailureCode | None) -> tuple[PerceptionService, Camera]:
    transport = MemoryTransport()
    camera = Camera(Node("sim", "r", transport), refusals, code)
    service = PerceptionService(Node("perception", "r", transport),
                                PerceptionConfig(capture_timeout_s=2.0))
    return service, camera


def test_a_rate_limited_capture_is_asked_again() -> None:
    service, camera = perception_and_camera(refusals=2, code=FailureCode.RATE_LIMITED)
    assert service._capture().sim_time == 1.0
    assert camera.asked == 3


@pytest.mark.parametrize("code", [FailureCode.TIMEOUT, None])
def test_any_other_refusal_ends_the_query_at_once(code: FailureCode | None) -> None:
    """Even one whose text says "rate limited": the code decides, not the words."""
    service, camera = perception_and_camera(refusals=1, code=code)
    with pytest.raises(Rejected, match=r"no image: .*rate limited") as refused:
        service._capture()
    assert camera.asked == 1
    assert refused.value.code is code  # carried on to whoever asked for the fruits
