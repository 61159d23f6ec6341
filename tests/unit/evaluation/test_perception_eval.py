"""The perception scores: COCO files and mAP where ignore regions neither reward nor punish,
precision and recall, and recall by visible share (the shipped model scored on an unseen world:
tests/integration/evaluation/test_perception_eval.py)."""

from __future__ import annotations

import numpy as np

from evaluation.coco import coco_map
from evaluation.perception_eval import (
    MAP_SCORE_FLOOR,
    Scores,
    precision_recall,
    recall_by_visible,
)
from services.perception.detector.inference import Detection


def test_ignore_regions_neither_reward_nor_punish() -> None:
    box = (10.0, 10.0, 30.0, 30.0)
    scores = Scores(truth=[[box]], ignored=[[(100.0, 100.0, 104.0, 104.0)]],
                    detections=[[Detection(box, 0.9), Detection((100.0, 100.0, 104.0, 104.0),
                                                                0.8),
                                 Detection((300.0, 300.0, 330.0, 330.0), MAP_SCORE_FLOOR / 2)]])
    truth, results = scores.coco_files(640, 480)
    assert [a["iscrowd"] for a in truth["annotations"]] == [0, 1]
    assert [r["score"] for r in results] == [0.9, 0.8]  # mAP ranks none below its floor
    assert coco_map(truth, results)[0] == 1.0  # the detection on the ignore region costs nothing
    precision, recall, tp, fp, total = precision_recall(scores, 0.5)
    assert (precision, recall, tp, fp, total) == (1.0, 1.0, 1, 0, 1)
    assert np.isfinite(coco_map(truth, results)[1])


def _row(shares: list[float], y: float = 0.0) -> list[tuple[float, ...]]:
    """A 30 px box for each fruit, side by side, 40 px apart."""
    return [(40.0 * i, y, 40.0 * i + 30, y + 30) for i in range(len(shares))]


def test_recall_by_visible_counts_each_bin_by_the_matching_of_precision_recall() -> None:
    # worked by hand: 3 fruits 30 % visible, 2 at 60 %, 4 at 90 %, over two images; found 1,
    # 2 and 3 of them, plus a false positive, a detection on an ignore region and one below the
    # threshold (on a 90 % fruit, which stays missed)
    first, second = [0.3, 0.9, 0.6, 0.3], [0.9, 0.3, 0.9, 0.6, 0.9]
    a, b = _row(first), _row(second)
    crowd = (0.0, 200.0, 30.0, 230.0)
    shifted = tuple(v + 5 for v in a[2])  # IoU 0.71 with the 60 % fruit it shifts from
    scores = Scores(
        truth=[a, b], visible=[first, second], ignored=[[], [crowd]],
        detections=[[Detection(a[1], 0.9), Detection(shifted, 0.8), Detection(a[0], 0.7)],
                    [Detection(b[0], 0.9), Detection(b[2], 0.9), Detection(b[3], 0.6),
                     Detection((500.0, 400.0, 530.0, 430.0), 0.9), Detection(crowd, 0.9),
                     Detection(b[4], 0.3)]])
    assert recall_by_visible(scores, 0.5) == {
        "25-50": {"fruits": 3, "found": 1, "recall": 0.3333},
        "50-75": {"fruits": 2, "found": 2, "recall": 1.0},
        "75-100": {"fruits": 4, "found": 3, "recall": 0.75}}
    assert precision_recall(scores, 0.5)[2:] == (6, 1, 9)  # the same matches, the same fruits
    truth, results = scores.coco_files(640, 480)  # the dump's fruits carry their visible share
    assert [note.get("visible") for note in truth["annotations"]] == first + second + [None]
    assert coco_map(truth, results)[0] > 0


def test_a_bin_holds_its_lower_edge_and_the_last_its_upper_one() -> None:
    shares = [0.25, 0.4999, 0.5, 0.7499, 0.75, 1.0]
    boxes = _row(shares)
    scores = Scores(truth=[boxes], visible=[shares], ignored=[[]],
                    detections=[[Detection(boxes[2], 0.9)]])  # the one exactly at 50 %
    assert recall_by_visible(scores, 0.5) == {
        "25-50": {"fruits": 2, "found": 0, "recall": 0.0},
        "50-75": {"fruits": 2, "found": 1, "recall": 0.5},
        "75-100": {"fruits": 2, "found": 0, "recall": 0.0}}
    # other edges: past the last one (0.5 here) a fruit is in no bin; an empty bin has no recall
    assert recall_by_visible(scores, 0.5, edges=(0.0, 0.25, 0.5)) == {
        "0-25": {"fruits": 0, "found": 0, "recall": None},
        "25-50": {"fruits": 3, "found": 1, "recall": 0.3333}}
