"""The pick's scenes with the crop in them: a fruit where the arm's hand is blocks that pose
for every pick but its own, and no longer once it is in the bin. The hand's place comes from
Pinocchio's frames of the URDF, not from the scene under test."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import description
from services.harvest.pick.crop import CropScenes
from services.harvest.pick.scene import Ball

POSE = np.array(description.STOW_JOINTS)


def _hand_in_link0(q: np.ndarray) -> np.ndarray:
    """Where the last arm joint is at q, in link0, by the URDF."""
    model = pin.buildModelFromUrdf(str(description.URDF_PATH))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    link0 = data.oMf[model.getFrameId(description.ARM_BASE_FRAME)]
    return (link0.inverse() * data.oMi[model.njoints - 1]).translation


@pytest.fixture(scope="module")
def crop() -> CropScenes:
    hand = _hand_in_link0(POSE)
    far = hand + np.array([0.0, 0.0, 3.0])  # a fruit nowhere near the arm
    return CropScenes([], {"on_hand": Ball("fruit/on_hand", hand, 0.04),
                           "far": Ball("fruit/far", far, 0.04)})


def test_a_fruit_at_the_hand_blocks_every_pick_but_its_own(crop) -> None:
    assert not crop.hanging().valid(POSE)
    assert not crop.picking("far").valid(POSE)
    assert crop.picking("on_hand").valid(POSE)


def test_a_fruit_in_the_bin_is_in_nobody_s_way() -> None:
    hand = _hand_in_link0(POSE)
    crop = CropScenes([], {"on_hand": Ball("fruit/on_hand", hand, 0.04)})
    crop.harvested("on_hand")
    assert crop.hanging().valid(POSE)

