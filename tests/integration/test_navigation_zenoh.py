"""The navigation service over real Zenoh, driving the simulator's DiffDrive without PyBullet."""

from __future__ import annotations

import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from description import MAX_ANGULAR_SPEED, MAX_LINEAR_SPEED
from fabric.action import ActionClient, GoalRejected
from fabric.node import Node, RequestError
from schemas.action import GoalStatus
from schemas.geometry import Pose2D, Twist2D, wrap_angle
from schemas.navigation import NavigateFeedback, NavigateGoal, NavigateResult, OccupancyGrid, Path
from schemas.sim import BaseCommand, BaseState
from schemas.world import Bounds, Obstacle, World
from services.navigation.config import NavigationConfig
from services.navigation.node import NavigationService
from services.sim.drive import DiffDrive
from tests.integration.probes import RawRequest
from tests.unit.worldmap.test_grid import tree
from tests.waiting import wait_for

pytestmark = pytest.mark.integration

START = Pose2D(x=0.0, y=-1.4, yaw=math.pi / 2)
AROUND_THE_CRATE = Pose2D(x=7.0, y=-1.4, yaw=math.pi / 2)
STEP_S = 0.04  # 25 Hz sim time
SPEEDUP = 5.0
STALE_S = 0.5


def crate_world() -> World:
    """Three trees along +x; a crate in the lane between the first and the last stop."""
    crate = Obstacle(id="crate1", kind="crate", center=(3.5, -1.5, 0.2), size=(0.6, 0.6, 0.4))
    # the crate stands where t2's nominal stop would be, and a world may not put a stop in an
    # obstacle: t2 is harvested from behind the crate
    t2 = tree("t2", 3.5).model_copy(update={"nominal_stop": Pose2D(x=3.5, y=-2.6,
                                                                   yaw=math.pi / 2)})
    return World(name="crate", seed=0, bounds=Bounds(x_min=-2, x_max=9, y_min=-4.5, y_max=1.5),
                 robot_start=START, trees=[tree("t1", 0.0), t2, tree("t3", 7.0)],
                 obstacles=[crate])


class FakeBase:
    """The simulator's own DiffDrive (limits, watchdog), stepped at 25 Hz of sim time, SPEEDUP
    times faster than real time, publishing BaseState: the simulator's base without PyBullet."""

    def __init__(self, node: Node, start: Pose2D) -> None:
        self._node, self.sim_time = node, 0.0
        self._drive = DiffDrive(start, timeout_s=STALE_S)
        self.commands: list[Twist2D] = []
        self.answered: list[float | None] = []  # each command's state_time
        self._lock, self._stop = threading.Lock(), threading.Event()
        node.subscribe(node.keys.cmd_vel, BaseCommand, self._on_command)
        self._thread = threading.Thread(target=self._run, name="fake-base", daemon=True)
        self._thread.start()

    @property
    def pose(self) -> Pose2D:
        with self._lock:
            return self._drive.pose

    @property
    def velocity(self) -> Twist2D:
        with self._lock:
            return self._drive.twist

    def _on_command(self, message: BaseCommand) -> None:
        with self._lock:
            self._drive.command(message.twist.linear, message.twist.angular, self.sim_time)
            self.commands.append(message.twist)
            self.answered.append(message.state_time)

    def _run(self) -> None:
        while not self._stop.wait(STEP_S / SPEEDUP):
            with self._lock:
                self.sim_time += STEP_S
                self._drive.step(STEP_S, self.sim_time)
                state = dict(sim_time=self.sim_time, pose=self._drive.pose,
                             velocity=self._drive.twist)
            self._node.publish(self._node.keys.base_state, BaseState, **state)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)


@dataclass
class Rig:
    client: ActionClient
    client_node: Node
    base: FakeBase
    paths: list[Path]
    grids: list[OccupancyGrid]


@pytest.fixture
def rig(make_node, tmp_path) -> Iterator[Rig]:
    world_file = tmp_path / "world.json"
    world_file.write_text(crate_world().model_dump_json())
    config = NavigationConfig(world=str(world_file), grid_period_s=1.0, feedback_rate_hz=20)
    navigation, sim, control = make_node("navigation"), make_node("sim"), make_node("control")
    paths: list[Path] = []
    grids: list[OccupancyGrid] = []
    control.subscribe(control.keys.path, Path, paths.append)
    control.subscribe(control.keys.grid, OccupancyGrid, grids.append)
    base = FakeBase(sim, START)
    service = threading.Thread(target=NavigationService(navigation, config).run, daemon=True)
    service.start()
    client = ActionClient(control, control.keys.navigate, NavigateGoal, NavigateFeedback,
                          NavigateResult)
    wait_for(lambda: control.transport.query(control.keys.navigate.send_goal, b"", 0.2),
             what="the navigate action")
    wait_for(lambda: "off the map" in _rejection(client, Pose2D(x=-50.0, y=0.0, yaw=0.0)),
             what="navigation to hear the base")
    yield Rig(client, control, base, paths, grids)
    navigation.shutdown.set()
    service.join(5)
    base.close()


def test_goal_around_an_obstacle_is_reached(rig: Rig) -> None:
    feedback: list[NavigateFeedback] = []
    handle = rig.client.send_goal(NavigateGoal(target=AROUND_THE_CRATE), feedback.append)
    outcome = handle.result(timeout=30)
    assert outcome.status is GoalStatus.SUCCEEDED, outcome.reason
    result = outcome.result
    assert result is not None and result.reached
    pose = rig.base.pose
    assert math.hypot(pose.x - AROUND_THE_CRATE.x, pose.y - AROUND_THE_CRATE.y) <= 0.10
    assert math.degrees(abs(wrap_angle(pose.yaw - AROUND_THE_CRATE.yaw))) <= 5.0
    assert result.position_error_m <= 0.05 and result.yaw_error_deg <= 2.0
    assert result.path_length_m > 7.0 and result.sim_seconds > 0
    # the state the goal ended on: what the executor waits for before judging the stop
    assert result.sim_time is not None and result.sim_time >= result.sim_seconds
    wait_for(lambda: rig.paths, what="the path")
    assert min(p.y for p in rig.paths[-1].poses) < -1.5 - 0.3 - 0.385  # passed outside the crate
    wait_for(lambda: any(f.phase == "done" for f in feedback), what="the last feedback")
    assert {"planning", "rotating", "driving", "aligning"} <= {f.phase for f in feedback}
    wait_for(lambda: rig.base.commands[-1] == Twist2D(linear=0.0, angular=0.0),
             what="a zero command")
    assert max(abs(c.linear) for c in rig.base.commands) <= MAX_LINEAR_SPEED
    assert max(abs(c.angular) for c in rig.base.commands) <= MAX_ANGULAR_SPEED
    # the follower's commands say which state they answer (the simulator's lockstep), and
    # increasingly so; the final stop says none
    followed = [t for t in rig.base.answered if t is not None]
    assert len(followed) > 20 and followed == sorted(followed)
    assert rig.base.answered[-1] is None


def test_goals_off_the_map_or_in_an_obstacle_are_rejected(rig: Rig) -> None:
    with pytest.raises(GoalRejected, match="off the map"):
        rig.client.send_goal(NavigateGoal(target=Pose2D(x=20.0, y=-1.4, yaw=0.0)))
    with pytest.raises(GoalRejected, match=r"goal footprint .* overlaps obstacle crate1 at"):
        rig.client.send_goal(NavigateGoal(target=Pose2D(x=3.5, y=-1.2, yaw=math.pi / 2)))
    with pytest.raises(GoalRejected, match="overlaps t2's trunk"):
        rig.client.send_goal(NavigateGoal(target=Pose2D(x=3.5, y=-0.5, yaw=math.pi / 2)))


def test_cancel_stops_the_base(rig: Rig) -> None:
    feedback: list[NavigateFeedback] = []
    handle = rig.client.send_goal(NavigateGoal(target=AROUND_THE_CRATE), feedback.append)
    wait_for(lambda: abs(rig.base.velocity.linear) > 0.3, what="the base to drive")
    assert handle.cancel().accepted
    outcome = handle.result(timeout=10)
    assert outcome.status is GoalStatus.CANCELED
    assert outcome.result is not None and not outcome.result.reached
    wait_for(lambda: rig.base.velocity == Twist2D(linear=0.0, angular=0.0),
             what="the base to stop")
    assert rig.base.commands[-1] == Twist2D(linear=0.0, angular=0.0)


def test_grid_is_published(rig: Rig) -> None:
    wait_for(lambda: rig.grids, what="the grid")
    grid = rig.grids[-1]
    assert grid.resolution == 0.05 and grid.width * grid.height > 0
    assert grid.origin_x < -2 and grid.origin_y < -4.5


@pytest.mark.parametrize("which", ["send_goal", "cancel_goal", "get_result"])
def test_bad_queries_get_error_replies_and_the_service_keeps_answering(rig: Rig,
                                                                       which: str) -> None:
    node, key = rig.client_node, getattr(rig.client_node.keys.navigate, which)
    replies = node.transport.query(key, b"\xff\x00garbage", timeout=2.0)
    assert len(replies) == 1 and not replies[0].ok
    with pytest.raises(RequestError, match="goal_id"):
        node.request(key, RawRequest('{"goal_id": 5, "header": "nope"}'), NavigateResult,
                     timeout=2.0)
    with pytest.raises(GoalRejected, match="off the map"):
        rig.client.send_goal(NavigateGoal(target=Pose2D(x=-50.0, y=0.0, yaw=0.0)))


def _rejection(client: ActionClient, target: Pose2D) -> str:
    try:
        client.send_goal(NavigateGoal(target=target)).cancel()
    except GoalRejected as exc:
        return str(exc)
    return "accepted"




