"""The harvest service on an in-memory fabric beside the real simulator service, with a stand-in
fruit service that reports the fruits a little off their truth (as perception would)."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

import description
from fabric.action import ActionClient, GoalRejected
from fabric.memory import MemoryBus, MemoryTransport
from fabric.node import Node
from schemas.action import GoalStatus
from schemas.base import Time
from schemas.geometry import Pose2D
from schemas.harvest import (
    HarvestFeedback,
    HarvestGoal,
    HarvestResult,
    PlanFruit,
    StationPlan,
    StationRequest,
)
from schemas.perception import FruitList, FruitQuery, LocateQuery, LocateReply, SceneUpdate
from schemas.world import Fruit
from services.harvest.config import HarvestConfig
from services.harvest.node import HarvestService
from services.sim.config import SimConfig
from services.sim.frames import Transform
from services.sim.node import SimService
from tests.localiser import localiser_at_start
from tests.sim_worlds import one_tree_world
from tests.waiting import wait_for

pytestmark = pytest.mark.integration

FRUITS = [Fruit(id=f"f{i}", tree_id="tree1", position=p, radius=0.04) for i, p in enumerate([
    (2.2, -0.6, 1.3), (1.8, -0.55, 1.1), (2.3, -0.45, 0.95)])]
PERCEPTION_ERROR_M = np.array([0.006, -0.004, 0.005])


def _fruit_service(node: Node) -> None:
    """Replies with every fruit as perception sees it (a few mm off), fused or from close by."""
    def reply(query: FruitQuery) -> FruitList:
        stamp = Time.now()
        fruits = [{"id": f.id, "radius_m": f.radius, "confidence": 0.9, "views": 1,
                   "image_stamp": stamp,
                   "position_base": {"x": 0.0, "y": 0.0, "z": 0.0},
                   "position_map": dict(zip("xyz", (np.array(f.position) + PERCEPTION_ERROR_M
                                                    ).tolist(), strict=True))}
                  for f in FRUITS]
        return FruitList(header=node.header(node.keys.fruits), image_stamp=stamp, sim_time=0.0,
                         detections=len(fruits), fruits=fruits, detect_ms=5.0, total_ms=50.0)

    def locate(query: LocateQuery) -> LocateReply:
        located = [{"position_map": dict(zip("xyz", (np.array(f.position) + PERCEPTION_ERROR_M / 2
                                                      ).tolist(), strict=True)),
                    "bearing_map": {"x": 0.0, "y": 1.0, "z": 0.0},
                    "radius_m": f.radius, "sigma_m": 0.002,
                    "box": {"x0": 200, "y0": 150, "x1": 340, "y1": 290, "score": 0.8}}
                   for f in FRUITS]
        return LocateReply(header=node.header(node.keys.locate), image_stamp=Time.now(),
                           sim_time=0.0, camera_map={"x": 0.0, "y": 0.0, "z": 0.0},
                           fruits=located, detect_ms=5.0)

    node.serve(node.keys.fruits, FruitQuery, reply)
    node.serve(node.keys.locate, LocateQuery, locate)


@pytest.fixture
def fleet(tmp_path, request):
    real_time_factor = getattr(request, "param", 20.0)
    bus = MemoryBus()
    world = one_tree_world(fruits=FRUITS, start=Pose2D(x=2.0, y=-1.2, yaw=math.pi / 2))
    (tmp_path / "world.json").write_text(world.model_dump_json())
    surveyed = tmp_path / "surveyed.json"
    surveyed.write_text(world.model_copy(update={"fruits": []}).model_dump_json())
    nodes = [Node(name, "test", MemoryTransport(bus))
             for name in ("sim", "harvest", "perception", "client", "localise")]
    sim = SimService(nodes[0], SimConfig(world=str(tmp_path / "world.json"), state_file=None,
                                         real_time_factor=real_time_factor))
    # built before the simulator runs: its loop at 20x starves a constructor of the GIL (~20 s)
    harvest = HarvestService(nodes[1], HarvestConfig(world=str(surveyed)))
    localiser_at_start(nodes[4], surveyed)
    threading.Thread(target=sim.run, daemon=True).start()
    threading.Thread(target=harvest.run, daemon=True).start()
    _fruit_service(nodes[2])
    yield nodes[3], sim
    for node in nodes:
        node.shutdown.set()
        node.close()


def _client(node: Node) -> ActionClient:
    return ActionClient(node, node.keys.harvest, HarvestGoal, HarvestFeedback, HarvestResult)


def _send(client: ActionClient, goal: HarvestGoal, feedback=None):
    deadline = time.monotonic() + 20
    while True:  # until the simulator's first states reached the harvest service
        try:
            return client.send_goal(goal, feedback)
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def test_basic_harvests_the_fruits_in_reach_as_the_simulator_judges(fleet) -> None:
    client, sim = fleet
    shown: list[SceneUpdate] = []
    client.subscribe(client.keys.harvest_markers, SceneUpdate, shown.append)
    phases: list[str] = []
    handle = _send(_client(client), HarvestGoal(system="basic", tree_id="tree1", new_tree=True),
                   lambda f: phases.append(f.phase))
    result = handle.result(timeout=240)
    assert result.status is GoalStatus.SUCCEEDED, result.reason
    outcomes = {o.fruit_id: o for o in result.result.outcomes}
    states = {f.fruit.id: f.state for f in sim._sim.fruits.items.values()}
    believed = {k for k, o in outcomes.items() if o.outcome == "harvested"}
    judged = {k for k, s in states.items() if s == "harvested"}
    assert len(judged) >= 2, (outcomes, states)
    assert believed == judged  # no fruit counted harvested that the simulator does not see so
    assert {"approach", "grasp", "retreat", "drop", "done"} <= set(phases)
    _shows_each_motion_and_outcome(shown, outcomes)
    assert result.result.sim_seconds > 0
    # the harvest hands the base back with the arm folded over it, ready to drive
    stowed = sim._on_loop(lambda: sim._sim.robot.arm_positions())
    assert np.allclose(stowed, description.STOW_JOINTS, atol=0.01), stowed
    again = _send(_client(client), HarvestGoal(system="basic", tree_id="tree1"))
    assert all(o.outcome == "skipped" and o.reason == "attempted already"
               for o in again.result(timeout=60).result.outcomes)  # no fruit attempted twice
    with pytest.raises(GoalRejected, match="no tree 'tree9'"):  # a goal says which tree
        _client(client).send_goal(HarvestGoal(system="basic", tree_id="tree9"))


def _shows_each_motion_and_outcome(shown: list[SceneUpdate], outcomes: dict) -> None:
    """The recording's markers: some planned tcp path ends on each harvested fruit (the straight
    move in puts the tcp on its centre), and each attempt is a sphere of its outcome's colour."""
    ends = np.array([[e.lines[0].points[-1].x, e.lines[0].points[-1].y, e.lines[0].points[-1].z]
                     for u in shown for e in u.entities if e.id == "arm/planned_tcp_path"])
    spheres = {e.id: e.spheres[0].color for u in shown for e in u.entities
               if e.id.startswith("outcome/")}
    for fruit_id, o in outcomes.items():
        if o.outcome == "skipped":
            continue
        colour = spheres[f"outcome/{fruit_id}"]
        assert (colour.g > colour.r) == (o.outcome == "harvested")
        if o.outcome == "harvested":
            p = o.position_map
            assert np.min(np.linalg.norm(ends - [p.x, p.y, p.z], axis=1)) < 0.01


@pytest.mark.parametrize("fleet", [1.0], indirect=True)  # real time: as a robot runs
def test_a_cancel_stops_the_arm_within_half_a_simulated_second(fleet) -> None:
    client, sim = fleet
    moving = threading.Event()
    handle = _send(_client(client), HarvestGoal(system="basic", tree_id="tree1", new_tree=True),
                   lambda f: f.phase == "approach" and moving.set())
    assert moving.wait(60)
    # the approach under way (the arm's last motion stays there once done: wait for a new one)
    motion = wait_for(lambda: (m := sim._sim.arm_motion) is not None and not m.done and m,
                      timeout=10, what="the approach's arm motion to start")
    handle.cancel()
    canceled_at = sim._sim.time
    wait_for(lambda: motion.done, timeout=10, what="the canceled motion to end")
    assert motion.stopped and sim._sim.time - canceled_at <= 0.5
    result = handle.result(timeout=30)
    assert result.status is GoalStatus.CANCELED


def test_stations_are_planned_for_fruits_out_of_reach(fleet) -> None:
    client, _ = fleet
    far = PlanFruit(id="far", position_map={"x": 3.2, "y": -0.5, "z": 1.2})
    plan = client.request(client.keys.stations, StationRequest(fruits=[far]), StationPlan,
                          timeout=60)
    assert plan.stations and plan.stations[0].fruit_ids == ["far"]
    assert math.hypot(plan.stations[0].pose.x - 3.2, plan.stations[0].pose.y + 0.5) < 1.2


def test_a_fruit_left_in_the_gripper_by_a_cut_short_pick_goes_to_the_bin_first(fleet) -> None:
    """As after a restart of the harvest service or the simulator mid-pick: the gripper holds
    a fruit the new goal knows nothing of."""
    client, sim = fleet

    def hold() -> None:  # f1 rides the tcp, as a grasp would leave it
        s = sim._sim
        s.place_bodies()
        tcp = Transform.from_pose(*s.robot.link_pose(description.TOOL_FRAME))
        s.fruits._carry(s.fruits.items["f1"], "in_gripper", description.TOOL_FRAME,
                        tcp.inverse().apply(s.fruits.items["f1"].position))
        s.fruits.holding = "f1"

    wait_for(lambda: sim._on_loop(lambda: True), 20, "the simulator's loop")
    sim._on_loop(hold)
    result = _send(_client(client), HarvestGoal(system="basic", tree_id="tree1",
                                                new_tree=True)).result(timeout=240)
    assert result.status is GoalStatus.SUCCEEDED, result.reason
    states = {f.fruit.id: f.state for f in sim._sim.fruits.items.values()}
    assert states["f1"] == "harvested" and sim._sim.fruits.holding is None
    # each later grasp started empty: what it believed it took is what the bin holds (the
    # stand-in perception still reports f1, so f1's own attempt closes on nothing)
    believed = {o.fruit_id for o in result.result.outcomes if o.outcome == "harvested"}
    assert believed and believed == {k for k, v in states.items() if v == "harvested"} - {"f1"}
