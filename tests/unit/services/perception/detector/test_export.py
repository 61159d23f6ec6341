"""The ONNX graph gives what torch gives, decoding included."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import torch

from evaluation.detector.data import DetectionSet, collate
from evaluation.detector.train import TrainReport
from services.perception.detector.export import OPSET, parity_error, run_onnx
from services.perception.detector.network import Decoded, YoloV5


def test_onnx_runtime_matches_torch_on_a_real_image(trained: TrainReport, disc_dataset: Path):
    model = YoloV5(num_classes=1)
    best = Path(trained.onnx_path).parent / "best.pt"
    model.load_state_dict(torch.load(best, weights_only=True)["model"])
    images, _ = collate([DetectionSet(disc_dataset, "val").load(0)])
    with torch.no_grad():
        expected = Decoded(model.eval())(images).numpy()[0]
    got = run_onnx(Path(trained.onnx_path), images.numpy())[0]
    assert got.shape == expected.shape == (12096, 5)
    assert parity_error(expected, got) < 1e-4 and trained.parity_error < 1e-4


def test_the_graph_is_opset_17_with_one_fixed_input(trained: TrainReport) -> None:
    graph = onnx.load(trained.onnx_path)
    assert [o.version for o in graph.opset_import if o.domain in ("", "ai.onnx")] == [OPSET]
    (images,) = graph.graph.input
    assert images.name == "images"
    assert [d.dim_value for d in images.type.tensor_type.shape.dim] == [1, 3, 384, 512]


def test_parity_error_is_relative_for_boxes_and_absolute_for_scores() -> None:
    expected = np.array([[500.0, 10.0, 0.5, 20.0, 0.5]])
    shift = np.array([[0.02, 0.0, 0.0, 0.0, 0.0]])
    assert np.isclose(parity_error(expected, expected + shift), 0.02 / 500)
    shift = np.array([[0.0, 0.0, 0.3, 0.0, 0.001]])
    assert np.isclose(parity_error(expected, expected + shift), 0.3)
