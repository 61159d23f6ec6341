"""Training augmentation: mosaic, scale/translate, HSV jitter, horizontal flip; seeded.

Images are uint8 H x W x 3 RGB at the network's input size; labels are (n, 5) float arrays of
class, x1, y1, x2, y2 in that image's pixels. Every random draw comes from the numpy Generator
passed in, so one seed gives one sample whatever ran before it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

Sample = tuple[np.ndarray, np.ndarray]
FILL = 114  # grey for the canvas the images do not cover, as YOLOv5


@dataclass(frozen=True)
class AugmentConfig:
    """Probabilities and ranges; `scale` and `translate` are fractions, the HSV gains too."""

    mosaic: float = 0.5  # half the samples whole frames: few epochs, validated on whole frames
    scale: float = 0.3
    translate: float = 0.1
    hsv_h: float = 0.015
    hsv_s: float = 0.7
    hsv_v: float = 0.4
    flip_lr: float = 0.5
    min_side_px: float = 2.0
    # A cut box is kept if a quarter of it is left: the dataset labels fruits 25 % visible
    min_area_kept: float = 0.25


def hsv_jitter(image: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig) -> np.ndarray:
    """Hue shifted, saturation and value scaled, each by a random amount within its gain."""
    dh, ks, kv = rng.uniform(-1, 1, 3) * (cfg.hsv_h, cfg.hsv_s, cfg.hsv_v) + (0, 1, 1)
    hue, sat, val = cv2.split(cv2.cvtColor(image, cv2.COLOR_RGB2HSV))
    x = np.arange(256, dtype=np.float64)
    # OpenCV's 8-bit hue runs 0..179, and red sits on the wrap, so shift modulo 180
    lut_hue = np.mod(x + dh * 180, 180).astype(np.uint8)
    lut_sat = np.clip(x * ks, 0, 255).astype(np.uint8)
    lut_val = np.clip(x * kv, 0, 255).astype(np.uint8)
    hsv = cv2.merge((cv2.LUT(hue, lut_hue), cv2.LUT(sat, lut_sat), cv2.LUT(val, lut_val)))
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


def flip_lr(image: np.ndarray, labels: np.ndarray) -> Sample:
    """The image mirrored left to right, boxes with it."""
    width = image.shape[1]
    flipped = labels.copy()
    flipped[:, 1], flipped[:, 3] = width - labels[:, 3], width - labels[:, 1]
    return np.ascontiguousarray(image[:, ::-1]), flipped


def mosaic(samples: list[Sample], rng: np.random.Generator, cfg: AugmentConfig) -> Sample:
    """Four images tiled round a random centre on a canvas twice their size each way.

    The four quadrants have random shares of the canvas; each image keeps its scale, and is cut
    where its quadrant ends, its boxes too (so none spills onto a neighbour's fruit-free
    pixels). `random_affine` then takes the canvas's middle.
    """
    h, w = samples[0][0].shape[:2]
    canvas = np.full((2 * h, 2 * w, 3), FILL, np.uint8)
    xc, yc = int(rng.uniform(0.5 * w, 1.5 * w)), int(rng.uniform(0.5 * h, 1.5 * h))
    # (canvas region, image region) per quadrant: top-left, top-right, bottom-left, bottom-right
    placements = (
        ((max(xc - w, 0), max(yc - h, 0), xc, yc), "end", "end"),
        ((xc, max(yc - h, 0), min(xc + w, 2 * w), yc), "start", "end"),
        ((max(xc - w, 0), yc, xc, min(yc + h, 2 * h)), "end", "start"),
        ((xc, yc, min(xc + w, 2 * w), min(yc + h, 2 * h)), "start", "start"),
    )
    out = []
    for (image, labels), ((x1, y1, x2, y2), x_from, y_from) in zip(
        samples, placements, strict=True
    ):
        ix = w - (x2 - x1) if x_from == "end" else 0
        iy = h - (y2 - y1) if y_from == "end" else 0
        canvas[y1:y2, x1:x2] = image[iy : iy + y2 - y1, ix : ix + x2 - x1]
        moved = labels.copy()
        moved[:, [1, 3]] += x1 - ix
        moved[:, [2, 4]] += y1 - iy
        out.append(clip_boxes(moved, (x1, y1, x2, y2), cfg))
    return canvas, np.concatenate(out)


def random_affine(
    image: np.ndarray,
    labels: np.ndarray,
    rng: np.random.Generator,
    cfg: AugmentConfig,
    out_hw: tuple[int, int],
) -> Sample:
    """Scaled about the image's centre and shifted, onto an `out_hw` image; boxes follow.

    Boxes are cut to the image (`clip_boxes`) and dropped when too thin or mostly cut off.
    """
    h, w = out_hw
    scale = rng.uniform(1 - cfg.scale, 1 + cfg.scale)
    tx = rng.uniform(0.5 - cfg.translate, 0.5 + cfg.translate) * w
    ty = rng.uniform(0.5 - cfg.translate, 0.5 + cfg.translate) * h
    cx, cy = image.shape[1] / 2, image.shape[0] / 2
    matrix = np.array([[scale, 0, tx - scale * cx], [0, scale, ty - scale * cy]])
    warped = cv2.warpAffine(
        image, matrix, (w, h), flags=cv2.INTER_LINEAR, borderValue=(FILL, FILL, FILL)
    )
    moved = labels.copy()
    moved[:, 1:5] = labels[:, 1:5] * scale + np.tile(matrix[:, 2], 2)
    return warped, clip_boxes(moved, (0, 0, w, h), cfg)


def clip_boxes(labels: np.ndarray, region: tuple[float, ...], cfg: AugmentConfig) -> np.ndarray:
    """Labels cut to `region` (x1, y1, x2, y2), less those left too thin or mostly cut off.

    Fruits are round, so a box is cut as the ellipse inscribed in it: a fruit cut at its side
    gets the cut part's own height, where clipping the box would keep the whole fruit's.
    """
    x1, y1, x2, y2 = region
    boxes = labels[:, 1:5].astype(np.float64)
    cx, cy = (boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2
    a = np.maximum((boxes[:, 2] - boxes[:, 0]) / 2, 1e-9)
    b = np.maximum((boxes[:, 3] - boxes[:, 1]) / 2, 1e-9)
    # Rows of an ellipse narrow away from its centre, so the cut part is widest on the row of
    # the region nearest the centre, and tallest on the nearest column
    half_w = a * np.sqrt(np.clip(1 - ((np.clip(cy, y1, y2) - cy) / b) ** 2, 0, 1))
    half_h = b * np.sqrt(np.clip(1 - ((np.clip(cx, x1, x2) - cx) / a) ** 2, 0, 1))
    cut = np.stack((np.maximum(cx - half_w, x1), np.maximum(cy - half_h, y1),
                    np.minimum(cx + half_w, x2), np.minimum(cy + half_h, y2)), 1)
    bw, bh = cut[:, 2] - cut[:, 0], cut[:, 3] - cut[:, 1]
    keep = (bw > cfg.min_side_px) & (bh > cfg.min_side_px)
    keep &= bw * bh > cfg.min_area_kept * 4 * a * b
    return np.concatenate((labels[:, :1], cut), 1).astype(np.float32)[keep]


def augmented(
    load: Callable[[int], Sample],
    index: int,
    count: int,
    rng: np.random.Generator,
    cfg: AugmentConfig,
) -> Sample:
    """Training sample `index` of `count`: a mosaic with three random others (probability
    `cfg.mosaic`) or the image alone, then scale/translate, HSV jitter and perhaps a flip."""
    first = load(index)
    out_hw = first[0].shape[:2]
    if rng.random() < cfg.mosaic:
        others = rng.integers(0, count, 3)
        image, labels = mosaic([first, *(load(int(i)) for i in others)], rng, cfg)
    else:
        image, labels = first
    image, labels = random_affine(image, labels, rng, cfg, out_hw)
    image = hsv_jitter(image, rng, cfg)
    if rng.random() < cfg.flip_lr:
        image, labels = flip_lr(image, labels)
    return image, labels
