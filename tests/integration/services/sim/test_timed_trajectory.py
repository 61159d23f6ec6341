"""The simulator plays a timed arm goal at its times (the trajectories themselves:
tests/unit/services/sim/test_timed_trajectory.py)."""

from __future__ import annotations

import numpy as np
import pytest

from schemas.sim import TrajectoryPoint
from tests.sim_worlds import one_tree_world
from tests.unit.services.sim.test_timed_trajectory import START, TIMES, _wave

pytestmark = pytest.mark.integration


def test_the_simulator_plays_a_timed_goal_at_its_times(make_sim) -> None:
    sim = make_sim(one_tree_world(fruits=[]))
    start = sim.robot.arm_positions()
    q, v = _wave(TIMES)
    offsets = q - START  # the same motion from wherever the arm stands
    points = [TrajectoryPoint(positions=(start + dq).tolist(), velocities=dv.tolist(),
                              time_from_start_s=float(t))
              for t, dq, dv in zip(TIMES, offsets, v, strict=True)]
    motion = sim.start_arm(points)
    step = sim.config.physics_step_s
    steps = round(TIMES[20] / step)
    for _ in range(steps):
        sim.step()
    expected = motion.trajectory.sample(steps * step)[0]
    np.testing.assert_allclose(sim.robot.arm_positions(), expected, atol=1e-4)
    while not motion.done:
        sim.step()
    np.testing.assert_allclose(sim.robot.arm_positions(), start + offsets[-1], atol=1e-4)
    with pytest.raises(ValueError, match="rad/s"):
        sim.start_arm([TrajectoryPoint(positions=start.tolist(), velocities=[9.0] * 6,
                                       time_from_start_s=1.0)])
