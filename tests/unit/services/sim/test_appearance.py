"""Each world looks its own: seeded fruit skins, foliage, soil, backdrop and light."""

from __future__ import annotations

import colorsys

import numpy as np

from services.sim.appearance import draw_appearance
from services.sim.worldgen import generate_world


def _hue(rgb: np.ndarray) -> float:
    """The hue of a mean colour, in turns, with reds just below 0 kept near 0."""
    h, _, _ = colorsys.rgb_to_hsv(*(rgb / 255.0))
    return h - 1.0 if h > 0.5 else h


def test_the_same_seed_looks_the_same_and_another_does_not() -> None:
    a, b = draw_appearance(generate_world(4)), draw_appearance(generate_world(4))
    other = draw_appearance(generate_world(5))
    assert a.light == b.light and a.backdrop == b.backdrop and a.leaves == b.leaves
    assert all(np.array_equal(a.fruit_skins[k], b.fruit_skins[k]) for k in a.fruit_skins)
    assert a.light != other.light and a.soil != other.soil and a.backdrop != other.backdrop


def test_fruit_skins_run_from_red_to_yellow_and_some_are_bicoloured() -> None:
    hues, bicoloured, skins = [], 0, 0
    for seed in range(6):
        for skin in draw_appearance(generate_world(seed)).fruit_skins.values():
            halves = skin[:, : skin.shape[1] // 4].reshape(-1, 3), skin[:, -4:].reshape(-1, 3)
            ends = [_hue(half.mean(axis=0)) for half in halves]
            hues.extend(ends)
            skins += 1
            # a blush changes the colour from one side of the skin to the other
            bicoloured += abs(ends[0] - ends[1]) > 0.02 or abs(
                float(halves[0].mean()) - float(halves[1].mean())) > 20
            assert skin.std(axis=(0, 1)).max() > 3  # speckled, not flat
    assert -0.03 <= min(hues) < 0.02 and 0.12 < max(hues) <= 0.18
    assert 0.15 < bicoloured / skins < 0.6


def test_light_and_foliage_vary_across_worlds() -> None:
    looks = [draw_appearance(generate_world(seed)) for seed in range(8)]
    directions = np.array([look.light.direction for look in looks])
    assert np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    assert (directions[:, 2] > 0).all()  # from above the ground
    assert np.ptp([look.light.ambient for look in looks]) > 0.1
    leaf_means = np.array([np.mean(look.leaves, axis=0)[:3] for look in looks])
    assert np.ptp(leaf_means, axis=0).max() > 0.05
