"""What camera captures may cost the sim loop: renders spaced in wall time, the last frame
again while nothing moved, a clear "rate limited" error otherwise (the limiter; the
simulator service under a flood of captures: tests/integration/services/sim/test_capture.py)."""

from __future__ import annotations

import numpy as np
import pytest

from schemas.failure import FailureCode
from services.sim.camera import Capture
from services.sim.capture import CaptureLimiter, Frame, RateLimited
from services.sim.config import CameraConfig
from services.sim.frames import Transform
from tests.clocks import FakeClock


def _frame(version: int) -> Frame:
    capture = Capture(rgb=np.zeros((2, 2, 3), np.uint8), depth_m=np.zeros((2, 2)))
    return Frame(capture, Transform.from_pose(np.zeros(3), np.array([0, 0, 0, 1.0])), 1.0,
                 version, "jpeg", None)


def test_renders_are_spaced_and_the_last_frame_answers_while_nothing_moved() -> None:
    clock = FakeClock()
    limiter = CaptureLimiter(0.5, clock=clock)
    assert limiter.admit(scene_version=3) is None  # the first renders at once
    frame = _frame(3)
    limiter.rendered(frame)
    clock.now += 0.2
    assert limiter.admit(scene_version=3) is frame  # nothing moved: the same picture
    with pytest.raises(RateLimited, match=r"rate limited: .* 0\.50 s .* ask again in 0\.30 s"):
        limiter.admit(scene_version=4)
    assert RateLimited.code is FailureCode.RATE_LIMITED  # what perception retries on
    clock.now += 0.3
    assert limiter.admit(scene_version=4) is None
    assert CaptureLimiter(0.0, clock=clock).admit(scene_version=9) is None


def test_the_interval_is_part_of_the_camera_config() -> None:
    assert CameraConfig().min_interval_s == 0.5
    with pytest.raises(ValueError, match="min_interval_s"):
        CameraConfig(min_interval_s=-1)
