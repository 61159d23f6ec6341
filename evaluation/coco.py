"""COCO box mAP of detections against ground truth, by faster-coco-eval.

Boxes are x1, y1, x2, y2 pixel arrays, one per image, all in one frame (IoU does not change
when both are scaled alike, so input or camera pixels give the same figures).
"""

from __future__ import annotations

import logging

import numpy as np
from faster_coco_eval import COCO, COCOeval_faster

_FRUIT = 1


def _xywh(box: np.ndarray) -> list[float]:
    x1, y1, x2, y2 = (float(v) for v in box)
    return [x1, y1, x2 - x1, y2 - y1]


def coco_ground_truth(truth: list[np.ndarray], image_wh: tuple[int, int]) -> dict:
    """The COCO dataset dict of one-class ground truth (image ids from 1)."""
    annotations = []
    for i, image_boxes in enumerate(truth):
        for box in image_boxes:
            annotations.append({
                "id": len(annotations) + 1, "image_id": i + 1, "category_id": _FRUIT,
                "bbox": _xywh(box), "area": float((box[2] - box[0]) * (box[3] - box[1])),
                "iscrowd": 0,
            })
    images = [{"id": i + 1, "width": image_wh[0], "height": image_wh[1]}
              for i in range(len(truth))]
    return {"images": images, "annotations": annotations,
            "categories": [{"id": _FRUIT, "name": "fruit"}]}


def coco_detections(boxes: list[np.ndarray], scores: list[np.ndarray]) -> list[dict]:
    """COCO result records for per-image boxes and scores."""
    return [
        {"image_id": i + 1, "category_id": _FRUIT, "bbox": _xywh(box), "score": float(score)}
        for i, (image_boxes, image_scores) in enumerate(zip(boxes, scores, strict=True))
        for box, score in zip(image_boxes, image_scores, strict=True)
    ]


def coco_map(
    truth: list[np.ndarray],
    boxes: list[np.ndarray],
    scores: list[np.ndarray],
    image_wh: tuple[int, int],
) -> tuple[float, float]:
    """(mAP50, mAP50-95) over all images; 0 when nothing was detected."""
    detections = coco_detections(boxes, scores)
    if not detections:
        return 0.0, 0.0
    quiet = logging.getLogger(__name__).debug
    gt = COCO(coco_ground_truth(truth, image_wh), print_function=quiet)
    evaluator = COCOeval_faster(gt, gt.loadRes(detections), "bbox", print_function=quiet)
    evaluator.run()
    return float(evaluator.stats[1]), float(evaluator.stats[0])
