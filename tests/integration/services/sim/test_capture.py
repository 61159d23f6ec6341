"""The simulator service under captures, on the in-memory fabric: a flood holds the loop for at
most the renders' share of the wall time and keeps the simulation near its factor, the last frame
answers again while nothing moved, every reply's truth goes to the evaluation key, and a
calibration board comes and goes by query (the limiter alone:
tests/unit/services/sim/test_capture.py)."""

from __future__ import annotations

import threading
import time

import pytest

from fabric.memory import MemoryTransport
from fabric.node import Node, RequestError
from schemas.failure import FailureCode
from schemas.geometry import Pose, Twist2D, Vector3
from schemas.sim import (
    BaseCommand,
    CalibrationBoardRequest,
    CalibrationBoardResponse,
    CameraFrame,
    CameraRequest,
    CameraTruth,
)
from services.sim.config import CameraConfig, SimConfig
from services.sim.node import SimService
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration


@pytest.fixture
def sim_service(tmp_path, request):
    """The simulator service on the in-memory fabric (factor 5), with a client node; a test may
    set camera fields (indirect parametrization)."""
    camera = CameraConfig(**getattr(request, "param", {}))
    world_file = tmp_path / "world.json"
    world_file.write_text(one_tree_world().model_dump_json())
    transport = MemoryTransport()
    sim_node, client = Node("sim", "r", transport), Node("client", "r", transport)
    service = SimService(sim_node, SimConfig(world=str(world_file), real_time_factor=5.0,
                                             state_file=None, camera=camera))
    thread = threading.Thread(target=service.run, name="sim-run")
    thread.start()
    yield service, client
    sim_node.shutdown.set()
    thread.join(10)
    assert not thread.is_alive()


# The default share, and one the flood's own pace cannot reach: each capture here also encodes
# its JPEG and replies under the capture lock (~30 ms), so even unlimited this flood leaves gaps
# near the default's d / 4 (measured unlimited: renders held the loop 0.67-0.89 of the wall
# time); at 0.5 the share bound is the limiter's doing whatever the machine.
@pytest.mark.parametrize("sim_service", [{}, {"max_render_share": 0.5}], indirect=True,
                         ids=["default-share", "share-0.5"])
def test_a_capture_flood_keeps_the_simulation_near_its_factor(sim_service) -> None:
    service, client = sim_service
    share = service._config.camera.max_render_share
    frame = client.request(client.keys.camera_capture, CameraRequest(), CameraFrame, timeout=10)
    assert frame.depth_png is not None
    stop = threading.Event()
    outcomes = {"frames": 0, "limited": 0, "other": []}

    def flood() -> None:  # no depth: less to encode between two asks, the harder flood
        while not stop.is_set():
            try:
                client.request(client.keys.camera_capture, CameraRequest(include_depth=False),
                               CameraFrame, timeout=10)
                outcomes["frames"] += 1
            except RequestError as exc:
                if exc.code is FailureCode.RATE_LIMITED:
                    outcomes["limited"] += 1
                else:
                    outcomes["other"].append(str(exc))

    def turn() -> None:  # the scene changes all the time: no frame may be answered again
        while not stop.is_set():
            client.publish(client.keys.cmd_vel, BaseCommand,
                           twist=Twist2D(linear=0.0, angular=0.5))
            stop.wait(0.02)

    threads = [threading.Thread(target=flood) for _ in range(2)] + [threading.Thread(target=turn)]
    # What the loop makes of the time renders leave it depends on the machine and its load (the
    # client floods from this process, sharing the simulator's interpreter lock and cores as a
    # peer elsewhere would not): at a share of 0.5 on a 2-core machine 4.3-5.5x idle, 1.5-2.8x
    # beside a second pytest worker; at the default 20 %, 1.4-5.3x. The share is the limiter's
    # guarantee (asserted in every window); the factor only has to show the loop still steps in
    # the time left to it: half of (1 - share) * 5, the best of up to three windows (load comes
    # and goes). How fast it steps is benchmarks/pace.py's to measure, not a test's.
    least = 0.5 * (1 - share) * 5
    stats, factors = service._stats, []
    took: list[float] = []  # every render's wall seconds, as the limiter is told them
    told = service._limiter.rendered
    service._limiter.rendered = lambda frame, took_s: (took.append(took_s), told(frame, took_s))
    for thread in threads:
        thread.start()
    try:
        rendered = 0
        for _ in range(3):
            sim0, renders0, held0 = service._sim.time, stats.renders, stats.render_seconds
            first = len(took)
            wall0 = time.monotonic()
            time.sleep(2.0)
            sim1, renders1, held1 = service._sim.time, stats.renders, stats.render_seconds
            wall = time.monotonic() - wall0
            renders, held = renders1 - renders0, (held1 - held0) / wall
            factors.append((sim1 - sim0) / wall)
            print(f"share {share}: factor {factors[-1]:.2f}, {renders} renders holding the loop "
                  f"{held:.3f} of the wall time")
            # renders held the loop for at most their share, and the window's edges one render:
            # each render ending in it is followed by a gap of d (1 - s) / s, so their sum is at
            # most s * wall + the longest (renders vary under load: not the mean)
            longest = max(took[max(0, first - 1):], default=0.0)
            assert held <= share + longest / wall + 0.01, (held, longest)
            rendered += renders  # a window may see none, its renders refused as too soon
            if rendered and factors[-1] > least:
                break
    finally:
        stop.set()
        for thread in threads:
            thread.join(15)
    assert rendered and max(factors) > least, f"{factors} x under the flood, {rendered} renders"
    assert outcomes["limited"] > outcomes["frames"] and not outcomes["other"]


# a frame interval longer than the test: the second capture is asked within it, at any speed
@pytest.mark.parametrize("sim_service", [{"frame_interval_s": 10.0}], indirect=True)
def test_a_frame_is_answered_again_while_nothing_moved(sim_service) -> None:
    service, client = sim_service
    first = client.request(client.keys.camera_capture, CameraRequest(include_depth=False),
                           CameraFrame, timeout=10)
    again = client.request(client.keys.camera_capture, CameraRequest(), CameraFrame, timeout=10)
    assert again.sim_time == first.sim_time and again.color_jpeg == first.color_jpeg
    assert first.depth_png is None and again.depth_png is not None  # depth made from the same
    assert service._stats.renders == 1 and service._stats.captures_reused == 1


def test_every_capture_reply_has_its_truth_on_the_evaluation_key(sim_service) -> None:
    service, client = sim_service
    truths: list[CameraTruth] = []
    arrived = threading.Event()

    def on_truth(message: CameraTruth) -> None:
        truths.append(message)
        arrived.set()

    client.subscribe(client.keys.camera_truth, CameraTruth, on_truth)
    assert client.keys.camera_truth == "orchard/r/sim/evaluation/camera_truth"
    frames = [client.request(client.keys.camera_capture, CameraRequest(), CameraFrame,
                             timeout=10) for _ in range(2)]  # a render, then the same again
    deadline = time.monotonic() + 5
    while len(truths) < 2 and time.monotonic() < deadline:
        arrived.wait(0.1)
    assert [t.stamp for t in truths] == [f.header.stamp for f in frames]
    assert [t.sim_time for t in truths] == [f.sim_time for f in frames]
    frame, truth = frames[0], truths[0]
    assert "camera_pose" not in frame.model_dump()
    known, true = frame.intrinsics, truth.intrinsics
    assert known.fx == 610.0 and true.fx != known.fx and abs(true.fx / known.fx - 1) <= 0.01
    assert truth.distortion == list(service._sim.camera_truth.distortion)
    assert truth.frame_id == frame.frame_id


def test_a_calibration_board_is_placed_and_removed_by_query(sim_service) -> None:
    service, client = sim_service
    key = client.keys.calibration_board
    pose = Pose(position=Vector3(x=1.0, y=0.0, z=1.0))
    placed = client.request(key, CalibrationBoardRequest(pose=pose, square_m=0.03),
                            CalibrationBoardResponse, timeout=10)
    assert placed.ok and placed.placed and len(service._sim.board) == 1 + 5 * 7
    removed = client.request(key, CalibrationBoardRequest(remove=True), CalibrationBoardResponse,
                             timeout=10)
    assert removed.ok and not removed.placed and not service._sim.board
    again = client.request(key, CalibrationBoardRequest(remove=True), CalibrationBoardResponse,
                           timeout=10)
    assert again.ok and again.reason == "there was no board"
    with pytest.raises(RequestError, match="needs a pose"):
        client.request(key, CalibrationBoardRequest(), CalibrationBoardResponse, timeout=10)
