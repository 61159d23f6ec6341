"""The one COCO scorer, training's and `orchard perception eval`'s: ignore regions are crowds, and
a detection on one is neither a true nor a false positive."""

from __future__ import annotations

import pytest

from evaluation.coco import coco_files, coco_map

FRUIT_A, FRUIT_B = (10.0, 10.0, 50.0, 50.0), (200.0, 100.0, 240.0, 150.0)
HIDDEN = (400.0, 300.0, 420.0, 320.0)  # an ignore region
NOTHING = (100.0, 300.0, 140.0, 340.0)  # no fruit there


def test_a_detection_on_an_ignore_region_is_neither_right_nor_wrong() -> None:
    # Ranked by score: the ignore region (0.9), A (0.8), nothing (0.7), B (0.6).
    # Ignored, that leaves A right, nothing wrong, B right: precision 1, 1/2, 2/3 at recall
    # 1/2, 1/2, 1. COCO's precision at each of its 101 recall points 0, 0.01 .. 1 is the best at
    # that recall or beyond: 1 up to recall 0.50 (51 points), 2/3 from 0.51 (50 points), so
    # AP = (51 + 50 * 2/3) / 101 = 253/303 = 0.835. Every box fits exactly: the same at every
    # IoU threshold, so mAP50-95 equals mAP50.
    # Counted as wrong it would give 1/2 (0, 1/2, 1/3, 1/2: best beyond is 1/2 everywhere);
    # counted as a fruit found, 0.916.
    truth_file, results = coco_files([[FRUIT_A, FRUIT_B]], [[HIDDEN]],
                                     [[HIDDEN, FRUIT_A, NOTHING, FRUIT_B]], [[0.9, 0.8, 0.7, 0.6]],
                                     (640, 480))
    map50, map50_95 = coco_map(truth_file, results)
    assert map50 == pytest.approx(253 / 303, abs=1e-9)
    assert map50_95 == pytest.approx(253 / 303, abs=1e-9)


def test_the_files_are_what_any_coco_scorer_reads() -> None:
    truth_file, results = coco_files([[FRUIT_A], []], [[HIDDEN], []], [[FRUIT_A], [NOTHING]],
                                     [[0.9], [0.5]], (640, 480))
    assert [(i["id"], i["width"], i["height"]) for i in truth_file["images"]] == \
        [(1, 640, 480), (2, 640, 480)]
    assert [(a["image_id"], a["bbox"], a["area"], a["iscrowd"])
            for a in truth_file["annotations"]] == [(1, [10.0, 10.0, 40.0, 40.0], 1600.0, 0),
                                                    (1, [400.0, 300.0, 20.0, 20.0], 400.0, 1)]
    assert [(r["image_id"], r["bbox"], r["score"]) for r in results] == \
        [(1, [10.0, 10.0, 40.0, 40.0], 0.9), (2, [100.0, 300.0, 40.0, 40.0], 0.5)]


def test_nothing_detected_scores_zero() -> None:
    assert coco_map(*coco_files([[FRUIT_A]], [[]], [[]], [[]], (640, 480))) == (0.0, 0.0)
