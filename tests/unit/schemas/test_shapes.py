"""The plane tests the world check and the bumper share: overlap is strict (touching is clear),
and a rotated box is met only where no edge normal separates it."""

from __future__ import annotations

import math

import pytest

from schemas.shapes import Box, Circle

UNIT = Box.at(0.0, 0.0, 0.0, 1.0, 0.5)  # 2 m by 1 m, along x


def test_a_circle_touching_an_edge_or_a_corner_is_clear_and_one_a_hair_nearer_meets() -> None:
    assert not UNIT.meets(Circle(1.5, 0.0, 0.5))  # touches the end
    assert UNIT.meets(Circle(1.5 - 1e-9, 0.0, 0.5))
    corner = 1.0 + 0.3 / math.sqrt(2)  # 0.3 from the corner (1, 0.5), diagonally out
    assert not UNIT.meets(Circle(corner + 1e-9, 0.5 + 0.3 / math.sqrt(2) + 1e-9, 0.3))
    assert UNIT.meets(Circle(corner - 1e-3, 0.5 + 0.3 / math.sqrt(2) - 1e-3, 0.3))


def test_boxes_sharing_an_edge_are_clear_and_a_diamond_is_met_by_its_tip() -> None:
    assert not UNIT.meets(Box.at(2.0, 0.0, 0.0, 1.0, 0.5))  # end to end
    # a square turned 45 degrees, half diagonal sqrt(2) * 0.2 = 0.283: its tip reaches x = 1
    # from x = 1.283, so it clears the unit box there and meets it 1 mm nearer
    tip = 0.2 * math.sqrt(2)
    assert not UNIT.meets(Box.at(1.0 + tip + 1e-9, 0.0, math.pi / 4, 0.2, 0.2))
    assert UNIT.meets(Box.at(1.0 + tip - 1e-3, 0.0, math.pi / 4, 0.2, 0.2))
    # beyond the unit box's corner the diamond's own edge normal is what separates them
    assert not UNIT.meets(Box.at(1.2, 0.7, math.pi / 4, 0.2, 0.2))


def test_corners_and_the_nearest_point_follow_the_yaw() -> None:
    turned = Box.at(1.0, 2.0, math.pi / 2, 1.0, 0.5)  # now along y
    corners = sorted((round(x, 9), round(y, 9)) for x, y in turned.corners())
    assert corners == [(0.5, 1.0), (0.5, 3.0), (1.5, 1.0), (1.5, 3.0)]
    assert turned.nearest(5.0, 2.2) == pytest.approx((1.5, 2.2))
    assert turned.nearest(1.1, 2.1) == pytest.approx((1.1, 2.1))  # inside: the point itself
