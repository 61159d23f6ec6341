"""The wind's sway: seeded, within its level's amplitude, on each fruit's pendulum, off by
default."""

from __future__ import annotations

import numpy as np
import pytest

from services.sim.config import SimConfig
from services.sim.wind import LEVELS, Wind, wind_for
from services.sim.worldgen import generate_world

FRUITS = generate_world(11).fruits
TIMES = np.arange(0.0, 60.0, 0.05)


def sway(wind: Wind) -> np.ndarray:
    return np.array([wind.displacement(t) for t in TIMES])  # (T, N, 3)


def test_wind_is_off_by_default() -> None:
    assert SimConfig(world="w.json").wind == "none"
    assert wind_for(FRUITS, "none", 0) is None


def test_the_same_seed_gives_the_same_motion_and_another_seed_another() -> None:
    a, b, c = (sway(wind_for(FRUITS, "moderate", seed)) for seed in (7, 7, 8))
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.005


@pytest.mark.parametrize("level", sorted(LEVELS))
def test_a_fruit_sways_within_its_levels_amplitude_and_really_moves(level) -> None:
    moved = sway(wind_for(FRUITS, level, 3))
    horizontal = np.linalg.norm(moved[:, :, :2], axis=2)
    amplitude = LEVELS[level].amplitude_m
    assert horizontal.max() <= amplitude + 1e-12
    assert np.median(horizontal.max(axis=0)) > 0.4 * amplitude  # every fruit's swing, typical


def test_each_fruit_stays_on_its_stem_sphere_below_the_pivot() -> None:
    wind = wind_for(FRUITS, "moderate", 3)
    moved = sway(wind)
    # the pivot hangs a stem's length above the fruit at rest
    pivot = np.column_stack([np.zeros((len(FRUITS), 2)), wind.length])
    radius = np.linalg.norm(moved - pivot[None], axis=2)
    np.testing.assert_allclose(radius, np.broadcast_to(wind.length, radius.shape), atol=1e-12)


def test_the_sway_is_slow_as_a_fruit_on_a_stem_is() -> None:
    moved = sway(wind_for(FRUITS, "moderate", 3))
    speed = np.linalg.norm(np.diff(moved, axis=0), axis=2) / 0.05
    # a 3 cm swing at periods of 1-4 s: no faster than 2 pi A / T_min, about 0.19 m/s
    assert speed.max() < 2 * np.pi * LEVELS["moderate"].amplitude_m / 1.0
