"""A YOLO-format dataset directory, read into memory at the network's input size, and batches.

Layout: `DIR/{train,val}/images/*.jpg` (RGB, 640x480) and `DIR/{train,val}/labels/*.txt` of the
same stem, one line per box `class cx cy w h`, normalised to the image; `DIR/dataset.json`
describes how it was made. An image without a label file has no fruit. Beside `labels/`,
`ignore/*.txt` of the same stem and format holds the image's ignore regions (fruits too hidden to
ask a detector for): validation's mAP, like `orchard perception eval`'s, neither rewards nor
punishes a detection on one; the loss does not use them. An image without an ignore file
(datasets written before there were any) has none.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import torch

from evaluation.detector.augment import AugmentConfig, Sample, augmented
from services.perception.detector.frame import INPUT_HW, to_input

Batch = tuple[torch.Tensor, torch.Tensor]


def read_labels(path: Path) -> np.ndarray:
    """(n, 5) class, cx, cy, w, h (normalised) from a YOLO label file; empty if none."""
    if not path.exists():
        return np.zeros((0, 5), np.float32)
    rows = [line.split() for line in path.read_text().splitlines() if line.strip()]
    return np.array(rows, np.float32).reshape(-1, 5)


def read_metadata(dataset_dir: Path) -> dict:
    """`dataset.json`, or {} when the directory has none."""
    path = Path(dataset_dir) / "dataset.json"
    return json.loads(path.read_text()) if path.exists() else {}


def _to_pixels(labels: np.ndarray) -> np.ndarray:
    """Normalised class, cx, cy, w, h to class, x1, y1, x2, y2 in input pixels."""
    h, w = INPUT_HW
    cx, cy, bw, bh = (labels[:, i] for i in range(1, 5))
    corners = np.stack((cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2), 1) * [w, h, w, h]
    return np.concatenate((labels[:, :1], corners), 1).astype(np.float32)


class DetectionSet:
    """One split; images are decoded and resized once, on first use, and kept."""

    def __init__(self, dataset_dir: Path, split: str):
        root = Path(dataset_dir) / split
        self.image_paths = sorted((root / "images").glob("*.jpg"))
        if not self.image_paths:
            raise FileNotFoundError(f"no images in {root / 'images'}")
        self.labels = [_to_pixels(read_labels(root / "labels" / f"{p.stem}.txt"))
                       for p in self.image_paths]
        # x1, y1, x2, y2 in input pixels: scored, never trained on
        self.ignored = [_to_pixels(read_labels(root / "ignore" / f"{p.stem}.txt"))[:, 1:5]
                        for p in self.image_paths]
        self._images: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.image_paths)

    def load(self, index: int) -> Sample:
        """Image `index` (input-sized RGB) and its labels (class, x1, y1, x2, y2 in pixels)."""
        if index not in self._images:
            bgr = cv2.imread(str(self.image_paths[index]), cv2.IMREAD_COLOR)
            if bgr is None:
                raise OSError(f"cannot read {self.image_paths[index]}")
            self._images[index] = to_input(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        return self._images[index], self.labels[index]


def collate(samples: list[Sample]) -> Batch:
    """Images as (B, 3, H, W) floats in 0..1; targets (n, 6): image, class, cx, cy, w, h,
    normalised, the loss's layout."""
    h, w = INPUT_HW
    images = torch.from_numpy(np.stack([s[0] for s in samples])).permute(0, 3, 1, 2)
    rows = []
    for i, (_, labels) in enumerate(samples):
        x1, y1, x2, y2 = (labels[:, k] for k in range(1, 5))
        box = np.stack(((x1 + x2) / 2 / w, (y1 + y2) / 2 / h, (x2 - x1) / w, (y2 - y1) / h), 1)
        rows.append(np.concatenate((np.full((len(labels), 1), i), labels[:, :1], box), 1))
    targets = torch.from_numpy(np.concatenate(rows).astype(np.float32)).reshape(-1, 6)
    return images.float().div_(255), targets


def train_batches(
    data: DetectionSet, batch: int, seed: int, epoch: int, cfg: AugmentConfig
) -> Iterator[Batch]:
    """One epoch of augmented batches in a seeded order; the last, short batch is dropped.

    Each sample's draws come from its own generator keyed by (seed, epoch, position), so a
    sample does not depend on how many draws the ones before it took.
    """
    order = np.random.default_rng((seed, epoch)).permutation(len(data))
    for start in range(0, len(order) - batch + 1, batch):
        samples = [
            augmented(data.load, int(index), len(data),
                      np.random.default_rng((seed, epoch, start + k)), cfg)
            for k, index in enumerate(order[start : start + batch])
        ]
        yield collate(samples)


def eval_batches(data: DetectionSet, batch: int) -> Iterator[Batch]:
    """The split in order, unaugmented."""
    for start in range(0, len(data), batch):
        yield collate([data.load(i) for i in range(start, min(start + batch, len(data)))])
