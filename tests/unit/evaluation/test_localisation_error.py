"""The localisation error: estimates and truths paired by sim time, whatever order they come in."""

from __future__ import annotations

import math

import pytest

from evaluation.localisation_error import LocalisationErrors
from schemas.base import Header, Time
from schemas.geometry import Pose2D, Twist2D
from schemas.sim import BaseState

STILL = Twist2D(linear=0.0, angular=0.0)


def state(t: float, x: float, y: float = 0.0, yaw: float = 0.0) -> BaseState:
    return BaseState(header=Header(stamp=Time(sec=0, nsec=0), source="test", sequence=0),
                     sim_time=t, pose=Pose2D(x=x, y=y, yaw=yaw), velocity=STILL)


def test_pairs_by_sim_time_in_any_order_and_sums_up() -> None:
    errors = LocalisationErrors()
    errors.add("truth", state(1.0, 0.0))
    errors.add("estimate", state(1.0, 0.3, 0.4, 0.1))  # 0.5 m, 0.1 rad
    errors.add("estimate", state(2.0, 1.0, yaw=3.1))
    errors.add("truth", state(2.0, 1.1, yaw=-3.1))  # 0.1 m, across the wrap: 2 pi - 6.2 rad
    errors.add("estimate", state(3.0, 9.0))  # never paired: not counted
    figures = errors.figures()
    yaw = [0.1, 2 * math.pi - 6.2]
    assert figures["samples"] == 2
    assert figures["position_rms_m"] == pytest.approx(math.sqrt((0.25 + 0.01) / 2), abs=1e-4)
    assert figures["position_max_m"] == pytest.approx(0.5)
    assert figures["yaw_max_deg"] == pytest.approx(math.degrees(max(yaw)), abs=1e-3)
    assert figures["yaw_rms_deg"] == pytest.approx(
        math.degrees(math.sqrt(sum(a * a for a in yaw) / 2)), abs=1e-3)
    assert figures["first_position_m"] == pytest.approx(0.5)


def test_a_restart_counts_from_then_and_nothing_heard_is_none() -> None:
    errors = LocalisationErrors()
    assert errors.figures() is None
    errors.add("truth", state(1.0, 0.0))
    errors.add("estimate", state(1.0, 0.3))
    errors.restart()
    errors.add("truth", state(2.0, 0.0))
    errors.add("estimate", state(2.0, 0.01))
    assert errors.figures()["position_max_m"] == pytest.approx(0.01)
