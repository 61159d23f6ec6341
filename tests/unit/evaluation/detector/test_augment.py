"""Augmentation moves the boxes with the pixels: discs drawn, augmented, found inside boxes."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from evaluation.detector.augment import (
    AugmentConfig,
    augmented,
    flip_lr,
    hsv_jitter,
    mosaic,
    random_affine,
)
from services.perception.detector.frame import INPUT_HW

H, W = INPUT_HW
RED = (255, 0, 0)


def _disc_sample(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Input-sized image: pure red discs on dull noise; labels class, x1, y1, x2, y2."""
    rng = np.random.default_rng(seed)
    image = rng.integers(0, 120, (H, W, 3), dtype=np.uint8)
    labels = []
    for cx, cy in ((90, 100), (300, 250), (430, 90)):
        r = int(rng.integers(15, 40))
        cv2.circle(image, (cx, cy), r, RED, -1)
        labels.append((0, cx - r, cy - r, cx + r + 1, cy + r + 1))
    return image, np.array(labels, np.float32)


def _red(image: np.ndarray) -> np.ndarray:
    return (image[..., 0] > 180) & (image[..., 1] < 90) & (image[..., 2] < 90)


def _check_boxes_cover_discs(image: np.ndarray, labels: np.ndarray) -> None:
    """Each box is the bounding box of the disc pixels around it (to 3 px: resampling blurs
    the edges), and the disc pixels are inside boxes, but for slivers whose boxes were dropped."""
    red = _red(image)
    inside = np.zeros_like(red)
    for _, x1, y1, x2, y2 in labels:
        top, left = max(int(y1) - 3, 0), max(int(x1) - 3, 0)
        ys, xs = np.nonzero(red[top : int(y2) + 4, left : int(x2) + 4])
        assert len(xs), (x1, y1, x2, y2)
        found = (left + xs.min(), top + ys.min(), left + xs.max() + 1, top + ys.max() + 1)
        assert np.allclose(found, (x1, y1, x2, y2), atol=3), (found, (x1, y1, x2, y2))
        inside[int(y1) : int(np.ceil(y2)) + 1, int(x1) : int(np.ceil(x2)) + 1] = True
    assert (red & ~inside).sum() <= 0.03 * red.sum()


def test_flip_mirrors_the_boxes() -> None:
    image, labels = _disc_sample(0)
    flipped, moved = flip_lr(image, labels)
    assert np.array_equal(flipped, image[:, ::-1])
    assert np.allclose(moved[0], (0, W - labels[0, 3], labels[0, 2], W - labels[0, 1],
                                  labels[0, 4]))
    _check_boxes_cover_discs(flipped, moved)


@pytest.mark.parametrize("seed", range(6))
def test_mosaic_then_scale_and_shift_keep_boxes_on_the_discs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cfg = AugmentConfig(scale=0.5, translate=0.2)
    canvas, labels = mosaic([_disc_sample(seed * 4 + k) for k in range(4)], rng, cfg)
    assert canvas.shape == (2 * H, 2 * W, 3)
    _check_boxes_cover_discs(canvas, labels)
    image, labels = random_affine(canvas, labels, rng, cfg, INPUT_HW)
    assert image.shape == (H, W, 3) and len(labels)
    _check_boxes_cover_discs(image, labels)


def test_a_whole_sample_is_seeded_and_keeps_its_boxes_on_the_discs() -> None:
    samples = [_disc_sample(k) for k in range(5)]
    cfg = AugmentConfig(hsv_h=0.0, hsv_s=0.0, hsv_v=0.0, flip_lr=1.0)
    first = augmented(samples.__getitem__, 0, 5, np.random.default_rng(7), cfg)
    again = augmented(samples.__getitem__, 0, 5, np.random.default_rng(7), cfg)
    other = augmented(samples.__getitem__, 0, 5, np.random.default_rng(8), cfg)
    assert np.array_equal(first[0], again[0]) and np.array_equal(first[1], again[1])
    assert not np.array_equal(first[0], other[0])
    _check_boxes_cover_discs(*first)


def test_hsv_jitter_changes_colour_not_geometry() -> None:
    image, _ = _disc_sample(1)
    cfg = dataclasses.replace(AugmentConfig(), hsv_s=0.0, hsv_v=0.0, hsv_h=0.015)
    jittered = hsv_jitter(image, np.random.default_rng(2), cfg)
    assert jittered.shape == image.shape and jittered.dtype == np.uint8
    assert np.array_equal(_red(jittered), _red(image))  # a 3-degree hue shift keeps red red
