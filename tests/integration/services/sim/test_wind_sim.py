"""Wind in the simulator: the fruits on the trees move (in the images and on the evaluation
key), seeded, and nothing else a planning service reads changes with it."""

from __future__ import annotations

import numpy as np
import pytest

from services.harvest.config import LOOK_JOINTS
from services.sim import messages
from services.sim.worldgen import generate_world

pytestmark = pytest.mark.integration
WORLD = generate_world(11)
START = WORLD.trees[0].nominal_stop


def _stepped(make_sim, seconds: float, **config):
    sim = make_sim(WORLD.model_copy(update={"robot_start": START}), **config)
    sim.robot.set_arm(LOOK_JOINTS[4])
    for _ in range(round(seconds / sim.config.physics_step_s)):
        sim.step()
    return sim


def _truth(sim) -> np.ndarray:
    return np.array([[f.position.x, f.position.y, f.position.z]
                     for f in messages.ground_truth(sim)["fruits"]])


def test_the_fruits_sway_on_the_evaluation_key_as_the_seed_says(make_sim) -> None:
    rest = np.array([f.position for f in WORLD.fruits])
    a, b = (_stepped(make_sim, 3.0, wind="moderate", seed=5) for _ in range(2))
    other = _stepped(make_sim, 3.0, wind="moderate", seed=6)
    moved = np.linalg.norm(_truth(a) - rest, axis=1)
    assert np.median(moved) > 0.002 and moved.max() <= 0.031
    np.testing.assert_array_equal(_truth(a), _truth(b))
    assert np.abs(_truth(a) - _truth(other)).max() > 0.002
    still = _stepped(make_sim, 3.0, seed=5)
    np.testing.assert_allclose(_truth(still), rest)


def test_the_camera_sees_the_sway(make_sim) -> None:
    sim = _stepped(make_sim, 1.0, wind="moderate")
    first = sim.capture()[0].rgb
    for _ in range(50):
        sim.step()
    assert np.mean(sim.capture()[0].rgb != first) > 0.001


def test_nothing_but_the_truth_and_the_images_changes_with_the_wind(make_sim) -> None:
    calm, windy = (_stepped(make_sim, 3.0, wind=level, seed=5) for level in ("none", "moderate"))
    for sim in (calm, windy):
        sim.place_bodies()
    assert messages.base_truth(calm) == messages.base_truth(windy)
    assert messages.odometry(calm) == messages.odometry(windy)
    assert messages.joint_state(calm) == messages.joint_state(windy)
    assert messages.laser_scan(calm, calm.scan()) == messages.laser_scan(windy, windy.scan())
    assert calm.contacts() == windy.contacts()
