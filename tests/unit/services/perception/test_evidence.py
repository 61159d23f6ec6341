"""Which weak detections add evidence: boxes written out by hand, with what each one shows."""

from __future__ import annotations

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
