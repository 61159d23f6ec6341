"""Which weak detections add evidence: boxes written out by hand, with what each one shows."""

from __future__ import annotations

import pytest

from services.perception.detector.inference import Detection
from services.perception.evidence import evidence

# world 21's tree5-f43 and -f39 from the lane, boxed at 0.85 and 0.78
F43 = Detection((509, 42, 603, 127), 0.85)
F39 = Detection((559, 82, 636, 179), 0.78)


def test_a_weak_box_round_a_cluster_the_confident_ones_show_adds_nothing() -> None:
    cluster = Detection((494, 23, 645, 181), 0.33)
    assert evidence([F43, F39, cluster], 0.5) == [F43, F39]


def test_a_weak_fragment_inside_a_confident_box_adds_nothing() -> None:
    fragment = Detection((592, 81, 637, 131), 0.31)
    assert evidence([F43, F39, fragment], 0.5) == [F43, F39]


def test_a_weak_box_elsewhere_is_evidence() -> None:
    half_hidden = Detection((481, 346, 524, 376), 0.43)  # world 21's tree3-f24, behind leaves
    assert evidence([F43, half_hidden], 0.5) == [F43, half_hidden]
    assert evidence([half_hidden], 0.5) == [half_hidden]


def test_every_confident_box_stays_whatever_overlaps_it() -> None:
    inner = Detection((592, 81, 637, 131), 0.6)
    assert evidence([F43, F39, inner], 0.5) == [F43, F39, inner]


# a confident box 80 px wide and 60 px high, centred on (140, 230)
CONFIDENT = Detection((100, 200, 180, 260), 0.9)


def test_a_weak_box_inside_a_confident_box_adds_nothing() -> None:
    # its centre (125, 220) lies in the confident box; the confident centre (140, 230) is
    # outside it: only the confident box holds the weak one's centre
    inside = Detection((115, 210, 135, 230), 0.4)
    assert evidence([CONFIDENT, inside], 0.5) == [CONFIDENT]


def test_a_weak_box_round_a_confident_box_adds_nothing() -> None:
    # it holds the confident centre (140, 230); its own centre (190, 255) is right of the
    # confident box: only the weak box holds the other's centre
    around = Detection((90, 190, 290, 320), 0.4)
    assert evidence([CONFIDENT, around], 0.5) == [CONFIDENT]


@pytest.mark.parametrize("centre", [(100, 230), (180, 230), (140, 200), (140, 260)],
                         ids=["left edge", "right edge", "top edge", "bottom edge"])
def test_a_weak_box_centred_on_a_confident_edge_adds_nothing(centre) -> None:
    x, y = centre
    weak = Detection((x - 10, y - 10, x + 10, y + 10), 0.4)  # 20 px: holds no other centre
    assert evidence([CONFIDENT, weak], 0.5) == [CONFIDENT]


@pytest.mark.parametrize("centre", [(99, 230), (181, 230), (140, 199), (140, 261)],
                         ids=["left", "right", "above", "below"])
def test_a_weak_box_centred_a_pixel_outside_a_confident_box_is_evidence(centre) -> None:
    x, y = centre
    weak = Detection((x - 10, y - 10, x + 10, y + 10), 0.4)
    assert evidence([CONFIDENT, weak], 0.5) == [CONFIDENT, weak]


def test_a_score_at_the_confident_threshold_is_confident() -> None:
    # two boxes round one centre: at 0.5 the second is confident and stays, below it not
    first = Detection((100, 200, 180, 260), 0.7)
    assert evidence([first, Detection((110, 210, 170, 250), 0.5)], 0.5) == [
        first, Detection((110, 210, 170, 250), 0.5)]
    assert evidence([first, Detection((110, 210, 170, 250), 0.49)], 0.5) == [first]
