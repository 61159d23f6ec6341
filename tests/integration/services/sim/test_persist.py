"""The simulator's state file: what it holds, written atomically, restored only where it belongs,
kept after a crash and deleted on a clean shutdown (which states are refused:
tests/unit/services/sim/test_persist.py)."""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest

import description
from fabric.memory import MemoryTransport
from fabric.node import Node
from schemas.geometry import Pose2D
from schemas.world import Fruit
from services.sim.config import SimConfig
from services.sim.frames import Transform
from services.sim.node import SimService
from services.sim.persist import ParentId, StateFile, world_id
from services.sim.simulator import Simulator
from tests.sim_worlds import one_tree_world

pytestmark = pytest.mark.integration

PARENT = ParentId(pid=1234, started=99)


def _world_with_fruit_at_tcp(make_sim):
    probe = make_sim(one_tree_world(fruits=[]))
    tcp = Transform.from_pose(*probe.robot.link_pose(description.TOOL_FRAME))
    return one_tree_world(fruits=[
        Fruit(id="apple", tree_id="tree1", position=tuple(tcp.translation), radius=0.04),
        Fruit(id="pear", tree_id="tree1", position=(2.2, -0.6, 1.3), radius=0.04)])


def _run(sim: Simulator, linear: float, angular: float, steps: int) -> None:
    for _ in range(steps):
        sim.command_base(linear, angular)
        sim.step()


def test_a_restored_simulator_has_the_robot_fruits_and_clock_where_they_were(make_sim) -> None:
    world = _world_with_fruit_at_tcp(make_sim)
    sim = make_sim(world, odom_noise=0.02)
    assert sim.grasp().ok
    sim.start_arm([[0.3, -0.2, 0.1, 0.0, -0.6, 0.5]])
    _run(sim, 0.6, 0.3, 300)
    _run(sim, 0.0, 0.0, 100)  # at rest, as the restored one starts
    assert sim.drive.linear == 0.0 and sim.drive.angular == 0.0
    saved = sim.snapshot("r", world_id(world), PARENT, 1.0)
    text = saved.model_dump_json()
    assert len(text) < 4000  # small: written twice a sim second

    fresh = make_sim(world, odom_noise=0.02)
    assert fresh.drive.pose == world.robot_start
    fresh.restore(type(saved).model_validate_json(text), time_ahead_s=0.51)
    assert fresh.time == pytest.approx(sim.time + 0.51)
    assert fresh.drive.pose == sim.drive.pose and fresh.odometry.pose == sim.odometry.pose
    assert fresh.drive.linear == 0.0  # at rest: no command survives a restart
    np.testing.assert_allclose(fresh.robot.arm_positions(), sim.robot.arm_positions(), atol=1e-12)
    np.testing.assert_allclose(fresh.robot.link_pose("base_link")[0],
                               sim.robot.link_pose("base_link")[0], atol=1e-12)
    assert fresh.fruits.holding == "apple"
    body, _ = fresh.client.getBasePositionAndOrientation(fresh.scene.fruits["apple"])
    np.testing.assert_allclose(body, sim.fruits.items["apple"].position, atol=1e-9)
    # the noise streams go on where they were, so both drift alike from here
    _run(sim, 0.5, 0.0, 50)
    _run(fresh, 0.5, 0.0, 50)
    assert fresh.odometry.pose == sim.odometry.pose


def test_a_state_that_does_not_fit_the_world_changes_nothing(make_sim) -> None:
    world = one_tree_world()
    saved = make_sim(world).snapshot("r", world_id(world), PARENT, 1.0)
    other = make_sim(one_tree_world(fruits=[]))
    with pytest.raises(ValueError, match="fruits"):
        other.restore(saved)
    assert other.time == 0.0 and other.drive.pose == world.robot_start


def test_the_state_file_is_written_atomically_and_locked(tmp_path, make_sim) -> None:
    world = one_tree_world()
    path = tmp_path / "deep" / "sim-state-r.json"
    store = StateFile.open(path)
    assert store is not None
    assert StateFile.open(path) is None  # a second simulator gets none
    assert store.load()[0] is None and "no state file" in store.load()[1]
    state = make_sim(world).snapshot("r", world_id(world), PARENT, 1.0)
    assert store.save(state) and store.save(state)
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name, path.name + ".lock"]
    assert store.load()[0] == state
    path.write_text('{"format": "orchard-sim-state/1", "robot": 5}')
    loaded, why = store.load()
    assert loaded is None and "not a simulator state" in why
    store.close(discard=False)
    assert path.exists()
    again = StateFile.open(path)  # the lock is free again
    assert again is not None
    again.close(discard=True)
    assert list(path.parent.iterdir()) == []


def _service(world_file, state_file, **config) -> tuple[SimService, Node, threading.Thread]:
    transport = MemoryTransport()
    node = Node("sim", "r", transport)
    service = SimService(node, SimConfig(world=str(world_file), real_time_factor=0.0,
                                         state_file=str(state_file), **config))
    return service, node, threading.Thread(target=service.run, name="sim-run")


class Crash(Exception):
    pass


def test_a_crash_keeps_the_state_a_restart_resumes_it_and_a_clean_stop_deletes_it(
        tmp_path, caplog) -> None:
    world_file = tmp_path / "world.json"
    world_file.write_text(one_tree_world().model_dump_json())
    state_file = tmp_path / "sim-state-{robot}.json"
    path = tmp_path / "sim-state-r.json"

    service, node, _ = _service(world_file, state_file)
    sim, real_step = service._sim, service._sim.step
    sim.command_base(0.5, 0.4)  # a single command: the watchdog stops the base after 0.5 s

    def step() -> None:
        real_step()
        if sim.time > 3.0:
            raise Crash("the loop died")

    sim.step = step  # type: ignore[method-assign]
    with pytest.raises(Crash):
        service.run()
    assert path.exists(), "a crash must leave the state for the restart"
    saved = json.loads(path.read_text())
    before = sim.drive.pose
    assert before.x > 0.1 and abs(saved["base_pose"]["x"] - before.x) < 1e-3
    assert saved["sim_time"] > 2.4
    node.close()

    with caplog.at_level("INFO", logger="services.sim.node"):
        service, node, thread = _service(world_file, state_file)
    assert "restored the state" in caplog.text
    restored = service._sim
    assert restored.drive.pose == before  # at rest long before the crash: exactly
    assert restored.time >= sim.time  # the clock goes on, never back
    thread.start()
    while restored.time < saved["sim_time"] + 2.0:
        node.shutdown.wait(0.01)
    node.shutdown.set()
    thread.join(10)
    assert not path.exists() and not path.with_name(path.name + ".lock").exists()
    node.close()

    with caplog.at_level("INFO", logger="services.sim.node"):
        service, node, _ = _service(world_file, state_file)
    assert "starting fresh" in caplog.text
    assert service._sim.drive.pose == one_tree_world().robot_start and service._sim.time == 0.0
    node.shutdown.set()
    service.run()
    node.close()


def test_a_state_file_of_another_world_is_not_resumed(tmp_path, caplog) -> None:
    world_file = tmp_path / "world.json"
    world_file.write_text(one_tree_world().model_dump_json())
    state_file = tmp_path / "state.json"
    service, node, _ = _service(world_file, state_file)
    service._sim.drive.pose = Pose2D(x=1.0, y=-1.5, yaw=0.0)
    service._save_state()
    service._store.close(discard=False)  # as a crash leaves it
    service._sim.close()
    node.close()
    world_file.write_text(one_tree_world(start=Pose2D(x=-1.0, y=-1.5, yaw=0.0)).model_dump_json())
    with caplog.at_level("INFO", logger="services.sim.node"):
        service, node, _ = _service(world_file, state_file)
    assert "starting fresh" in caplog.text and "has changed" in caplog.text
    assert service._sim.drive.pose.x == -1.0
    node.shutdown.set()
    service.run()
    node.close()


def test_no_state_file_when_it_is_null(tmp_path) -> None:
    world_file = tmp_path / "world.json"
    world_file.write_text(one_tree_world().model_dump_json())
    assert SimConfig(world="w").state_file == "run/sim-state-{robot}.json"
    node = Node("sim", "r", MemoryTransport())
    service = SimService(node, SimConfig(world=str(world_file), state_file=None,
                                         real_time_factor=0.0))
    assert service._store is None
    node.shutdown.set()
    service.run()
    node.close()
    assert list(tmp_path.iterdir()) == [world_file]
