"""The trained network to ONNX, decoding included, checked against torch in ONNX Runtime.

Graph: input `images` (1, 3, 384, 512) float32 RGB in 0..1; output `predictions` (1, N, 5):
every anchor's box centre x, y, width, height in input pixels and its score. Opset 17.
"""

from __future__ import annotations

import copy
import warnings
from pathlib import Path

import numpy as np
import onnxruntime as ort
import torch

from services.perception.detector.frame import INPUT_HW
from services.perception.detector.network import Decoded, YoloV5

OPSET = 17
PARITY_TOLERANCE = 1e-4


def export_onnx(model: YoloV5, path: Path, seed: int = 0) -> float:
    """Write `model` (eval mode, decoded) to `path`; returns the largest difference between
    ONNX Runtime's and torch's outputs on a seeded random image, raising if over 1e-4 (scores;
    boxes relative to their size, as float32 pixels near 500 carry ~3e-5 of rounding)."""
    decoded = Decoded(copy.deepcopy(model).to(memory_format=torch.contiguous_format)).eval()
    image = torch.rand((1, 3, *INPUT_HW), generator=torch.Generator().manual_seed(seed))
    path.parent.mkdir(parents=True, exist_ok=True)
    # The TorchScript exporter (deprecated, hence the silenced warnings) handles this static
    # graph for a third of the torch.export one's CPU time (6 s against 19 s here)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            decoded, (image,), str(path), opset_version=OPSET, input_names=["images"],
            output_names=["predictions"], dynamo=False,
        )
    with torch.no_grad():
        expected = decoded(image).numpy()[0]
    got = run_onnx(path, image.numpy())[0]
    error = parity_error(expected, got)
    if error > PARITY_TOLERANCE:
        raise AssertionError(f"ONNX Runtime differs from torch by {error:.2e}")
    return error


def run_onnx(path: Path, images: np.ndarray) -> np.ndarray:
    """The graph's output for a (B, 3, H, W) float32 batch, on CPU."""
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return session.run(None, {session.get_inputs()[0].name: images})[0]


def parity_error(expected: np.ndarray, got: np.ndarray) -> float:
    """Largest difference of two (N, 5) outputs: boxes relative to max(1, |value|), scores
    absolute."""
    boxes = np.abs(got[:, :4] - expected[:, :4]) / np.maximum(1.0, np.abs(expected[:, :4]))
    return float(max(boxes.max(), np.abs(got[:, 4] - expected[:, 4]).max()))
