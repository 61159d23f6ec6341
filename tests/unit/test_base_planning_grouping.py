"""The paper's group orientation (3.6.3): the principal yaw of a set of base yaws."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.harvest.grouping import principal_yaw


@pytest.mark.parametrize("centre", [math.pi, -math.pi, math.pi - 0.05, -math.pi + 0.05])
def test_principal_yaw_near_pi_stays_wrapped(centre):
    yaws = np.angle(np.exp(1j * (centre + np.linspace(-0.1, 0.1, 9))))  # straddles +-pi
    yaw = principal_yaw(yaws)
    assert -math.pi <= yaw <= math.pi
    assert abs(np.angle(np.exp(1j * (yaw - centre)))) < 1e-6


def test_principal_yaw_of_one_direction_is_that_direction():
    assert principal_yaw(np.full(5, 0.7)) == pytest.approx(0.7)
