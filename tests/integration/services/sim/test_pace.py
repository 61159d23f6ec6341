"""Simulated time is exact at any pace: the simulator service on the in-memory fabric at 1x and
unpaced plays a timed arm goal at its times, stops a base left without commands after its
watchdog's 0.5 s of sim time, and keeps a follower's commands in step with the states they
answer (the pieces: tests/unit/services/sim/test_loop.py, test_lockstep.py)."""

from __future__ import annotations

import queue
import threading

import numpy as np
import pytest

from fabric.action import ActionClient
from fabric.memory import MemoryTransport
from fabric.node import Node
from schemas.action import GoalStatus
from schemas.geometry import Twist2D
from schemas.sim import (
    ArmTrajectoryFeedback,
    ArmTrajectoryGoal,
    ArmTrajectoryResult,
    BaseCommand,
    BaseState,
    JointState,
    Odometry,
    TrajectoryPoint,
)
from services.sim.config import SimConfig
from services.sim.node import SimService
from tests.sim_worlds import one_tree_world
from tests.unit.services.sim.test_timed_trajectory import START, TIMES, _wave
from tests.waiting import wait_for

pytestmark = pytest.mark.integration
PACES = [pytest.param(1.0, id="1x"), pytest.param(0.0, id="unpaced")]


@pytest.fixture
def sim_at(tmp_path):
    """`sim_at(factor)`: the simulator service at that pace, and a client node."""
    started: list[tuple[Node, threading.Thread]] = []

    def start(factor: float) -> tuple[SimService, Node]:
        world = tmp_path / "world.json"
        world.write_text(one_tree_world(fruits=[]).model_dump_json())
        transport = MemoryTransport()
        node, client = Node("sim", "r", transport), Node("client", "r", transport)
        service = SimService(node, SimConfig(world=str(world), real_time_factor=factor,
                                             state_file=None))
        thread = threading.Thread(target=service.run, name="sim-run")
        thread.start()
        started.append((node, thread))
        return service, client

    yield start
    for node, thread in started:
        node.shutdown.set()
        thread.join(10)
        assert not thread.is_alive()


@pytest.mark.parametrize("factor", PACES)
def test_a_timed_arm_goal_plays_at_its_times(sim_at, factor: float) -> None:
    service, client = sim_at(factor)
    joints: list[JointState] = []
    client.subscribe(client.keys.joint_states, JointState, joints.append)
    arm = ActionClient(client, client.keys.arm, ArmTrajectoryGoal, ArmTrajectoryFeedback,
                       ArmTrajectoryResult)
    to_start = ArmTrajectoryGoal(points=[TrajectoryPoint(positions=START.tolist())])
    assert arm.send_goal(to_start).result(timeout=30).status is GoalStatus.SUCCEEDED
    q, v = _wave(TIMES)
    points = [TrajectoryPoint(positions=p.tolist(), velocities=dv.tolist(),
                              time_from_start_s=float(t))
              for t, p, dv in zip(TIMES, q, v, strict=True)]
    joints.clear()
    result = arm.send_goal(ArmTrajectoryGoal(points=points)).result(timeout=30)
    assert result.status is GoalStatus.SUCCEEDED
    step = service._config.physics_step_s
    assert result.result.duration_s == pytest.approx(TIMES[-1], abs=step + 1e-9)
    # every joint state sent while it played is the trajectory at that state's own sim time
    moving = [j for j in joints if np.any(np.abs(j.velocity) > 0)]
    assert len(moving) > 10
    began = moving[0].sim_time - step  # the first moving state is one step into the motion
    for state in moving:
        expected = [np.interp(state.sim_time - began, TIMES, q[:, i]) for i in range(6)]
        np.testing.assert_allclose(state.position, expected, atol=0.005)  # 10 ms of motion


@pytest.mark.parametrize("factor", PACES)
def test_the_watchdog_stops_the_base_after_half_a_second_of_sim_time(sim_at,
                                                                      factor: float) -> None:
    service, client = sim_at(factor)
    states: list[BaseState] = []
    client.subscribe(client.keys.base_truth, BaseState, states.append)
    wait_for(lambda: states, timeout=5, what="base states")
    client.publish(client.keys.cmd_vel, BaseCommand, twist=Twist2D(linear=0.3, angular=0.0))
    wait_for(lambda: any(s.velocity.linear > 0 for s in states), timeout=5, what="the drive")
    wait_for(lambda: states[-1].velocity.linear == 0.0 and len(states) > 5, timeout=10,
             what="the stop")
    moving = [s for s in states if s.velocity.linear > 0]
    commanded = moving[0].sim_time  # within a state period (0.04 s) of the command
    at_speed = [s for s in moving if s.velocity.linear == pytest.approx(0.3)]
    slowing = next(s for s in moving if s.sim_time > at_speed[-1].sim_time)
    timeout = service._config.cmd_timeout_s
    assert slowing.sim_time - commanded == pytest.approx(timeout, abs=0.04 + 1e-6)


def test_unpaced_a_followers_command_applies_before_the_next_state(sim_at) -> None:
    """A follower that answers every odometry message (as it does through the localiser's
    estimate, stamped with its time), slowly (50 ms, many steps' worth unpaced even
    on a loaded machine), with a speed that flips between states: the simulator waits for each
    answer, so by the next state the base has sped up or slowed down toward it."""
    service, client = sim_at(0.0)
    answered: dict[float, float] = {}  # state time -> the speed commanded in answer
    speeds: dict[float, float] = {}  # state time -> the base's speed then
    stop = threading.Event()
    heard: queue.SimpleQueue[Odometry] = queue.SimpleQueue()

    def follow(state: Odometry) -> None:
        # the in-memory fabric delivers on the publisher's thread: the answer is thought out on
        # the follower's own, as over Zenoh, so the simulator's loop truly has to wait for it
        speeds[round(state.sim_time, 4)] = state.twist.linear
        heard.put(state)

    def answer() -> None:
        while not stop.is_set():
            try:
                state = heard.get(timeout=0.1)
            except queue.Empty:
                continue
            if len(answered) >= 40:
                continue
            speed = 0.4 if len(answered) % 2 == 0 else 0.0
            stop.wait(0.05)  # thinking: longer than the loop takes for a step, even when busy
            answered[round(state.sim_time, 4)] = speed
            client.publish(client.keys.cmd_vel, BaseCommand,
                           twist=Twist2D(linear=speed, angular=0.0), state_time=state.sim_time)

    follower = threading.Thread(target=answer, name="follower")
    follower.start()
    client.subscribe(client.keys.odom, Odometry, follow)
    wait_for(lambda: len(answered) >= 40, timeout=20, what="forty answers")
    timeouts = service._lockstep.timeouts  # before the follower goes quiet
    waits = service._stats.lockstep_waits
    stop.set()
    follower.join(5)
    period = 1 / service._config.state_rate_hz
    checked = 0
    for state_time, speed in sorted(answered.items())[5:35]:
        now, later = speeds[state_time], speeds.get(round(state_time + period, 4))
        if later is None or abs(speed - now) < 0.01:
            continue
        assert np.sign(later - now) == np.sign(speed - now), state_time
        checked += 1
    assert checked >= 20
    assert waits >= 30 and timeouts == 0  # a wait for (nearly) every answer


class _ExpressLog(MemoryTransport):
    """The in-memory fabric, noting which keys each publication went express on."""

    def __init__(self) -> None:
        super().__init__()
        self.express: dict[str, set[bool]] = {}

    def publish(self, key: str, payload: bytes, express: bool = True) -> None:
        self.express.setdefault(key.rsplit("/", 1)[-1], set()).add(express)
        super().publish(key, payload, express)


def test_what_a_follower_waits_for_goes_express_and_the_rest_is_batched(tmp_path) -> None:
    """Odometry (the follower's lockstep, through the localiser) and the scan go at once; the
    clock, the true base state, joints and transforms, which nobody waits for, ride with them
    (a fifth of a put's cost)."""
    world = tmp_path / "world.json"
    world.write_text(one_tree_world(fruits=[]).model_dump_json())
    transport = _ExpressLog()
    node, client = Node("sim", "r", transport), Node("client", "r", transport)
    service = SimService(node, SimConfig(world=str(world), real_time_factor=0.0,
                                         state_file=None))
    thread = threading.Thread(target=service.run, name="sim-run")
    thread.start()
    try:
        client.publish(client.keys.cmd_vel, BaseCommand, twist=Twist2D(linear=0.2, angular=0.0))
        wait_for(lambda: {"base_state", "scan", "clock", "odom", "joint_states", "tf"}
                 <= transport.express.keys(), timeout=10, what="every state published")
    finally:
        node.shutdown.set()
        thread.join(10)
    assert transport.express["odom"] == {True} and transport.express["scan"] == {True}
    for key in ("clock", "base_state", "joint_states", "tf"):
        assert transport.express[key] == {False}, key
