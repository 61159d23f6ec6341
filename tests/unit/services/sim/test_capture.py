"""What camera captures may cost the sim loop: renders spaced in simulated time (the camera's
frame rate) and by a share of the wall time (the flood limit), the last frame again while nothing
moved, a clear "rate limited" error otherwise (the limiter; the simulator service under a flood
of captures: tests/integration/services/sim/test_capture.py)."""

from __future__ import annotations

import numpy as np
import pytest

from schemas.failure import FailureCode
from services.sim.camera import Capture
from services.sim.capture import CaptureLimiter, Frame, RateLimited
from services.sim.config import CameraConfig
from services.sim.frames import Transform
from tests.clocks import FakeClock

FPS30 = 1 / 30


def _frame(version: int, sim_time: float = 1.0) -> Frame:
    capture = Capture(rgb=np.zeros((2, 2, 3), np.uint8), depth_m=np.zeros((2, 2)))
    return Frame(capture, Transform.from_pose(np.zeros(3), np.array([0, 0, 0, 1.0])), sim_time,
                 version, "jpeg", None)


def test_the_frame_rate_counts_simulated_time_not_wall_time() -> None:
    wall = FakeClock()
    limiter = CaptureLimiter(FPS30, max_render_share=1.0, clock=wall)
    assert limiter.admit(scene_version=3, sim_time=1.0) is None  # the first renders at once
    frame = _frame(3, sim_time=1.0)
    limiter.rendered(frame, took_s=0.1)
    # a paced-down simulator: a whole wall second went by, only 1/60 s of simulated time
    wall.now += 1.0
    assert limiter.admit(scene_version=3, sim_time=1.0 + 1 / 60) is frame  # nothing moved
    with pytest.raises(RateLimited, match=r"rate limited: .* 0\.033 s of simulated time .* "
                                          r"ask again in 0\.017 s of simulated time"):
        limiter.admit(scene_version=4, sim_time=1.0 + 1 / 60)
    assert RateLimited.code is FailureCode.RATE_LIMITED  # what perception retries on
    # an unpaced one: 1/30 s of simulated time went by in almost no wall time
    wall.now += 1e-4
    assert limiter.admit(scene_version=4, sim_time=1.0 + FPS30) is None
    assert limiter.admit(scene_version=4, sim_time=1.0 + 10 * FPS30) is None
    assert CaptureLimiter(0.0, 1.0, clock=wall).admit(scene_version=9, sim_time=0.0) is None


def test_renders_hold_the_loop_for_at_most_their_share_of_the_wall_time() -> None:
    wall = FakeClock()
    limiter = CaptureLimiter(0.0, max_render_share=0.8, clock=wall)
    frame = _frame(3)
    limiter.rendered(frame, took_s=0.1)  # the gap after it: 0.1 * 0.2 / 0.8 = 0.025 s
    wall.now += 0.02
    assert limiter.admit(scene_version=3, sim_time=5.0) is frame  # however much sim time
    with pytest.raises(RateLimited, match=r"at most 80 % of the wall time .* "
                                          r"ask again in 0\.005 s$"):
        limiter.admit(scene_version=4, sim_time=5.0)
    wall.now += 0.006
    assert limiter.admit(scene_version=4, sim_time=5.0) is None
    # a client asking back to back: each render admitted as soon as the gap allows
    start, held = wall.now, 0.0
    for i in range(100):
        while True:
            try:
                if limiter.admit(scene_version=5, sim_time=5.0) is None:
                    break
            except RateLimited:
                pass
            wall.now += 0.001
        took = 0.09 + 0.04 * (i % 2)  # 0.09-0.13 s renders
        wall.now += took
        held += took
        limiter.rendered(_frame(5), took_s=took)
    assert 0.78 < held / (wall.now - start) <= 0.8
    # a client that looks at its frames (~30 ms and more between captures) never meets it
    limiter.rendered(_frame(6), took_s=0.13)
    wall.now += 0.0325
    assert limiter.admit(scene_version=7, sim_time=5.0) is None
    # a share of 1: no flood limit
    none = CaptureLimiter(0.0, max_render_share=1.0, clock=wall)
    none.rendered(_frame(1), took_s=0.1)
    assert none.admit(scene_version=2, sim_time=1.0) is None


def test_both_limits_must_allow_a_render() -> None:
    for wall_later, sim_later, says in ((0.2, 0.01, r"0\.023 s of simulated time$"),  # 1/30 s not
                                        (0.05, 1.0, r"of the wall time .* in 0\.050 s$")):  # 0.1
        wall = FakeClock()
        limiter = CaptureLimiter(FPS30, max_render_share=0.5, clock=wall)
        limiter.rendered(_frame(1, sim_time=0.0), took_s=0.1)  # the flood gap after it: 0.1 s
        wall.now += wall_later
        with pytest.raises(RateLimited, match=says):
            limiter.admit(scene_version=2, sim_time=sim_later)


def test_the_limits_are_part_of_the_camera_config() -> None:
    camera = CameraConfig()
    assert camera.frame_interval_s == pytest.approx(1 / 30) and camera.max_render_share == 0.8
    assert "min_interval_s" not in CameraConfig.model_fields
    for bad in ({"frame_interval_s": -1}, {"max_render_share": 0}, {"max_render_share": 1.5}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            CameraConfig(**bad)
    with pytest.raises(ValueError, match="max_render_share"):
        CaptureLimiter(FPS30, max_render_share=0.0)
