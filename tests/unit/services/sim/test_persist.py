"""Which saved simulator states are refused: another robot's, a changed world's, another
parent's (the state file itself, with a simulator:
tests/integration/services/sim/test_persist.py)."""

from __future__ import annotations

import os

from schemas.geometry import Pose2D
from services.sim.persist import ParentId, SimState, mismatch, parent_id, world_id
from tests.sim_worlds import one_tree_world

PARENT = ParentId(pid=1234, started=99)


def test_states_are_refused_for_another_robot_world_or_parent() -> None:
    world = one_tree_world()
    ident = world_id(world)
    moved = one_tree_world(start=Pose2D(x=0.5, y=-1.5, yaw=0.0))
    assert world_id(moved).name == ident.name and world_id(moved).digest != ident.digest
    saved = SimState(robot="r", world=ident, parent=PARENT, saved_at=0.0, sim_time=3.0,
                     base_pose=world.robot_start, odom_pose=Pose2D(x=0, y=0, yaw=0),
                     arm_positions=[0.0] * 6, fruits=[])
    assert mismatch(saved, "r", ident, PARENT) is None
    assert "robot 'r'" in mismatch(saved, "other", ident, PARENT)
    assert "has changed" in mismatch(saved, "r", world_id(moved), PARENT)
    assert "another parent" in mismatch(saved, "r", ident, ParentId(pid=1234, started=100))
    me = parent_id()
    assert me.pid == os.getppid() and me == parent_id()
