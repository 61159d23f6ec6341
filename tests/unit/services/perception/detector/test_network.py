"""The network's shapes, strides and box decoding."""

from __future__ import annotations

import torch

from services.perception.detector.frame import INPUT_HW
from services.perception.detector.network import ANCHORS, STRIDES, YoloV5, decode


def test_three_scales_at_strides_8_16_32_with_three_anchors_each_all_decoded() -> None:
    model = YoloV5(num_classes=1).eval()
    with torch.no_grad():
        maps = model(torch.zeros((1, 3, *INPUT_HW)))
        decoded = decode(maps, model.detect.anchors, 1)
    h, w = INPUT_HW
    assert [tuple(m.shape) for m in maps] == [(1, 3, h // s, w // s, 6) for s in STRIDES]
    assert decoded.shape == (1, 3 * sum((h // s) * (w // s) for s in STRIDES), 5)


def test_the_n_size_has_yolov5ns_channels_and_about_1_8_million_parameters() -> None:
    model = YoloV5(num_classes=1)
    # v5n: 16..256 channels through the backbone, one class: 1.77 M (v5n for 80 classes: 1.9 M)
    assert model.backbone.out_channels == (64, 128, 256)
    assert 1.7e6 < sum(p.numel() for p in model.parameters()) < 1.85e6


def test_zero_logits_decode_to_the_cell_centre_and_the_anchor_size() -> None:
    # sigmoid(0) = 0.5: centre = cell + 2 * 0.5 - 0.5 = cell + 0.5, size = anchor * (2 * 0.5)^2
    h, w = INPUT_HW
    maps = [torch.zeros((1, 3, h // s, w // s, 6)) for s in STRIDES]
    out = decode(maps, torch.tensor(ANCHORS, dtype=torch.float32), num_classes=1)[0]
    first_p4 = 3 * (h // 8) * (w // 8)
    p4_anchor1_cell = first_p4 + 1 * (h // 16) * (w // 16) + 2 * (w // 16) + 5  # row 2, column 5
    assert torch.allclose(out[p4_anchor1_cell], torch.tensor([5.5 * 16, 2.5 * 16, 62, 45, 0.5]))
