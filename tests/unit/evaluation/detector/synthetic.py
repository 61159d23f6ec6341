"""A tiny detection dataset made on the spot: coloured discs on noise, YOLO layout."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

WIDTH, HEIGHT = 640, 480


def disc_image(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """An RGB 640x480 image of `count` non-overlapping discs on noise, and their boxes
    (n, 4) x1, y1, x2, y2 in pixels."""
    image = rng.integers(0, 256, (HEIGHT, WIDTH, 3), dtype=np.uint8)
    image = cv2.GaussianBlur(image, (0, 0), 3)  # darker, smoother noise than the discs
    boxes: list[tuple[float, ...]] = []
    while len(boxes) < count:
        r = int(rng.integers(14, 50))
        cx, cy = int(rng.integers(r, WIDTH - r)), int(rng.integers(r, HEIGHT - r))
        if any(abs(cx - (b[0] + b[2]) / 2) < r + (b[2] - b[0]) / 2 + 4
               and abs(cy - (b[1] + b[3]) / 2) < r + (b[3] - b[1]) / 2 + 4 for b in boxes):
            continue
        colour = (int(rng.integers(200, 256)), int(rng.integers(0, 160)), 0)
        cv2.circle(image, (cx, cy), r, colour, -1)
        boxes.append((cx - r, cy - r, cx + r + 1, cy + r + 1))
    return image, np.array(boxes, np.float64).reshape(-1, 4)


def write_dataset(root: Path, seed: int, counts: dict[str, int]) -> Path:
    """`counts` images per split under `root`, 1-4 discs each; returns `root`."""
    rng = np.random.default_rng(seed)
    for split, n in counts.items():
        (root / split / "images").mkdir(parents=True)
        (root / split / "labels").mkdir(parents=True)
        for i in range(n):
            image, boxes = disc_image(rng, int(rng.integers(1, 5)))
            cv2.imwrite(str(root / split / "images" / f"{i:04d}.jpg"),
                        cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
            lines = [f"0 {(x1 + x2) / 2 / WIDTH:.6f} {(y1 + y2) / 2 / HEIGHT:.6f} "
                     f"{(x2 - x1) / WIDTH:.6f} {(y2 - y1) / HEIGHT:.6f}"
                     for x1, y1, x2, y2 in boxes]
            (root / split / "labels" / f"{i:04d}.txt").write_text("\n".join(lines) + "\n")
    return root
