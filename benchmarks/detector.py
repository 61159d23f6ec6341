"""Speed of the fruit detector (issue 8) per 640x480 frame, ONNX Runtime against eager torch,
measured in the same run, two threads each, batch 1.

  onnx detect:  what the service runs: resize to 384x512, ONNX Runtime, threshold, NMS, boxes
                back in frame pixels (`Detector.detect`)
  onnx graph:   the ONNX Runtime session alone on a prepared input
  torch eager:  the same network and decoding in eager torch (no_grad, channels-last, the faster
                layout here), on the same input; weights from --weights, else random ones, which
                cost the same arithmetic

Median of 50 frames after 5 warm-up runs, the runtimes taking turns; frames are the --images
JPEGs (cycled), else a synthetic frame. Prints a table and, with --json, a JSON line. The
machine is shared with other work: compare the rows of one run, not runs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from services.perception.detector.frame import to_input
from services.perception.detector.inference import MODEL_PATH, Detector, to_tensor
from services.perception.detector.network import Decoded, YoloV5

WARMUP = 5
FRAMES = 50
THREADS = 2


def _frames(images: Path | None) -> list[np.ndarray]:
    """RGB 640x480 frames: the JPEGs in `images`, or one frame of noise and discs."""
    if images is not None:
        paths = sorted(images.glob("*.jpg"))[:FRAMES]
        return [cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB) for p in paths]
    rng = np.random.default_rng(0)
    frame = cv2.GaussianBlur(rng.integers(0, 256, (480, 640, 3), dtype=np.uint8), (0, 0), 3)
    for _ in range(8):
        centre = (int(rng.integers(40, 600)), int(rng.integers(40, 440)))
        cv2.circle(frame, centre, int(rng.integers(10, 40)), (230, 60, 20), -1)
    return [frame]


def _median_ms(runs: dict[str, Callable[[np.ndarray], object]], frames: list[np.ndarray]):
    """Median ms of each runner; they take turns frame by frame, so a busy spell on the
    shared machine slows them alike."""
    for k in range(WARMUP):
        for run in runs.values():
            run(frames[k % len(frames)])
    times: dict[str, list[float]] = {key: [] for key in runs}
    for k in range(FRAMES):
        for key, run in runs.items():
            started = time.perf_counter()
            run(frames[k % len(frames)])
            times[key].append((time.perf_counter() - started) * 1e3)
    return {key: statistics.median(values) for key, values in times.items()}


def _torch_model(weights: Path | None) -> Decoded:
    model = YoloV5(num_classes=1)
    if weights is not None:
        model.load_state_dict(torch.load(weights, weights_only=True)["model"])
    return Decoded(model.eval().to(memory_format=torch.channels_last))


def measure(model_path: Path, weights: Path | None, images: Path | None) -> dict:
    """Median ms per frame of each runtime, the model's size and parameter count."""
    torch.set_num_threads(THREADS)
    frames = _frames(images)
    detector = Detector(model_path, threads=THREADS)
    session, name = detector.session, detector.input_name
    net = _torch_model(weights)

    def eager(frame: np.ndarray) -> None:
        x = torch.from_numpy(to_tensor(to_input(frame)))
        with torch.no_grad():
            net(x.contiguous(memory_format=torch.channels_last))

    medians = _median_ms({
        "onnx_detect_ms": detector.detect,
        "onnx_graph_ms": lambda f: session.run(None, {name: to_tensor(to_input(f))}),
        "torch_eager_ms": eager,
    }, frames)
    params = sum(p.numel() for p in net.parameters())
    return {**medians, "model_bytes": model_path.stat().st_size, "params": params,
            "frames": len(frames)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, default=MODEL_PATH, help="the ONNX file")
    parser.add_argument("--weights", type=Path, help="best.pt for the torch row")
    parser.add_argument("--images", type=Path, help="a folder of 640x480 JPEG frames")
    parser.add_argument("--json", action="store_true", help="also print one JSON line")
    args = parser.parse_args()
    result = measure(args.model, args.weights, args.images)
    print(f"{'runtime':<14}{'median ms/frame':>16}")
    for key in ("onnx_detect_ms", "onnx_graph_ms", "torch_eager_ms"):
        print(f"{key[:-3]:<14}{result[key]:>16.1f}")
    print(f"model {result['model_bytes'] / 1e6:.1f} MB, {result['params'] / 1e6:.2f} M parameters,"
          f" {result['frames']} distinct frames")
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
