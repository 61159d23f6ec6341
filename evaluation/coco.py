"""COCO box mAP of detections against ground truth with ignore regions, by faster-coco-eval: the
one scorer of training's validation and of `orchard perception eval`, so both report the same
figure for the same boxes.

Boxes are x1, y1, x2, y2 pixels, a list or an (n, 4) array per image, all in one frame (IoU does
not change when both are scaled alike, so input or camera pixels give the same figures). An
ignore region is a COCO crowd annotation (`iscrowd` 1): a detection on it counts neither as a
true nor as a false positive, and no detection is missed there.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence

from faster_coco_eval import COCO, COCOeval_faster

_FRUIT = 1
Boxes = Iterable[Sequence[float]]  # one image's boxes: x1, y1, x2, y2 rows


def coco_files(truth: Sequence[Boxes], ignored: Sequence[Boxes], boxes: Sequence[Boxes],
               scores: Sequence[Iterable[float]],
               image_wh: tuple[int, int]) -> tuple[dict, list[dict]]:
    """The COCO ground truth (image ids from 1; ignore regions as crowds) and the detection
    results, as faster-coco-eval and pycocotools read them: per image, its truth, its ignore
    regions, and the boxes found with their scores."""
    width, height = image_wh
    images, annotations, results = [], [], []
    for i, (kept, crowds, found, found_scores) in enumerate(
            zip(truth, ignored, boxes, scores, strict=True), start=1):
        images.append({"id": i, "width": width, "height": height, "file_name": f"{i:05d}.jpg"})
        for crowd, image_boxes in ((0, kept), (1, crowds)):
            for box in image_boxes:
                x, y, w, h = _xywh(box)
                annotations.append({"id": len(annotations) + 1, "image_id": i,
                                    "category_id": _FRUIT, "bbox": [x, y, w, h], "area": w * h,
                                    "iscrowd": crowd})
        results += [{"image_id": i, "category_id": _FRUIT, "score": float(score),
                     "bbox": _xywh(box)}
                    for box, score in zip(found, found_scores, strict=True)]
    truth_file = {"images": images, "annotations": annotations,
                  "categories": [{"id": _FRUIT, "name": "fruit"}]}
    return truth_file, results


def coco_map(truth_file: dict, results: list[dict]) -> tuple[float, float]:
    """(mAP50, mAP50-95) of `coco_files`' output; 0 when nothing was detected."""
    if not results:
        return 0.0, 0.0
    quiet = logging.getLogger(__name__).debug
    truth = COCO(truth_file, print_function=quiet)
    evaluator = COCOeval_faster(truth, truth.loadRes(results), "bbox", print_function=quiet)
    evaluator.run()
    return float(evaluator.stats[1]), float(evaluator.stats[0])


def _xywh(box: Sequence[float]) -> list[float]:
    x1, y1, x2, y2 = (float(v) for v in box)
    return [x1, y1, x2 - x1, y2 - y1]
