"""The jaws' closing volume, on made-up fruits about a tcp (its z the approach axis): the
URDF's fingers reach from 0.02 m behind the tcp (the palm's face) to 0.03 m ahead."""

from __future__ import annotations

import numpy as np
import pytest

import description
from schemas.world import Fruit
from services.sim.frames import Transform
from services.sim.fruits import Fruits, JawVolume

RADIUS = 0.04
VOLUME = JawVolume(description.jaws(), share=0.5)
TCP = Transform(np.array([1.0, -1.0, 1.0]), np.eye(3))


def test_the_jaws_are_the_urdfs_fingers_and_palm() -> None:
    jaws = description.jaws()
    assert (jaws.palm_z, jaws.tip_z) == pytest.approx((-0.02, 0.03))
    assert jaws.depth_m == pytest.approx(0.05)
    assert (jaws.gap_m, jaws.pad_width_m) == pytest.approx((0.066, 0.02))


def _fruits(at) -> Fruits:
    return Fruits([Fruit(id="apple", tree_id="t", position=tuple(TCP.apply(at)),
                         radius=RADIUS)],
                  {"apple": 7})


@pytest.mark.parametrize(("at", "held"), [
    ((0.0, 0.0, 0.0), True),
    ((0.49 * RADIUS, 0.0, 0.0), True),
    ((0.6 * RADIUS, 0.0, 0.0), False),  # beside the centre, across the approach axis
    ((0.0, -0.6 * RADIUS, 0.0), False),
    ((0.0, 0.0, 0.029), True),  # at the tips
    ((0.0, 0.0, 0.035), False),  # beyond the fingers' depth
    ((0.0, 0.0, -0.025), False),  # behind the palm's face
])
def test_a_grasp_holds_a_fruit_whose_centre_is_in_the_closing_volume(at, held) -> None:
    fruits = _fruits(at)
    outcome = fruits.grasp(TCP, "tcp", VOLUME)
    assert outcome.ok is held and (fruits.holding == "apple") is held
    assert fruits.items["apple"].state == ("in_gripper" if held else "on_tree")
    assert "apple" not in outcome.public and (held or "apple" in outcome.reason)


def test_the_closed_fingers_bring_the_fruit_onto_their_mid_plane() -> None:
    fruits = _fruits((0.01, 0.015, 0.02))
    assert fruits.grasp(TCP, "tcp", VOLUME).ok
    np.testing.assert_allclose(fruits.items["apple"].offset, (0.01, 0.0, 0.02))


def test_the_mouth_is_between_the_fingers_ahead_of_the_palm() -> None:
    assert VOLUME.in_mouth(np.array([0.0, 0.0, 0.2]))  # ahead, on the axis
    assert VOLUME.in_mouth(np.array([0.05, 0.032, 0.0]))  # off it, still between them
    assert not VOLUME.in_mouth(np.array([0.0, 0.034, 0.0]))  # in a finger
    assert not VOLUME.in_mouth(np.array([0.0, 0.0, -0.021]))  # behind the palm's face
