"""Target assignment on a hand-worked case, CIoU against a scalar formula, the loss's gradient."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from evaluation.detector.loss import LossWeights, YoloLoss, assign, ciou
from services.perception.detector.network import ANCHORS


def _rows(a) -> set[tuple]:
    return {(int(an), int(i), int(j), *(round(float(v), 4) for v in box))
            for an, i, j, box in zip(a.anchor, a.gi, a.gj, a.box, strict=True)}


def test_assignment_matches_anchors_by_shape_and_adds_the_two_nearest_neighbour_cells() -> None:
    anchors = torch.tensor([[1.0, 1.0], [2.0, 2.0], [8.0, 8.0]])  # grid cells
    # On an 8x8 grid: centre (2.25, 5.75), size 1.5. Ratios to the anchors 1.5, 1.33, 5.3: the
    # first two fit (< 4). The centre is in the left half of its column (left neighbour,
    # column 1) and the lower half of its row (neighbour below, row 6).
    targets = torch.tensor([[0, 0, 2.25 / 8, 5.75 / 8, 1.5 / 8, 1.5 / 8]])
    got = assign(targets, anchors, (8, 8), anchor_t=4.0)
    own, left, below = (0.25, 0.75), (1.25, 0.75), (0.25, -0.25)
    expected = {(a, i, j, *xy, 1.5, 1.5)
                for a in (0, 1) for (i, j), xy in zip(((2, 5), (1, 5), (2, 6)), (own, left, below),
                                                      strict=True)}
    assert _rows(got) == expected
    assert set(got.image.tolist()) == {0} and set(got.cls.tolist()) == {0}


def test_a_centre_on_the_first_column_and_mid_row_gets_its_own_cell_only() -> None:
    anchors = torch.tensor([[1.0, 1.0], [2.0, 2.0], [8.0, 8.0]])
    # Centre (0.25, 3.5), size 6: anchors 2 and 3 fit (3, 1.33), anchor 1 does not (6). Column 0
    # has no left neighbour; x's fraction 0.25 is not nearer the right; y's 0.5 is in neither half.
    targets = torch.tensor([[1, 0, 0.25 / 8, 3.5 / 8, 6 / 8, 6 / 8]])
    got = assign(targets, anchors, (8, 8), anchor_t=4.0)
    assert _rows(got) == {(1, 0, 3, 0.25, 0.5, 6.0, 6.0), (2, 0, 3, 0.25, 0.5, 6.0, 6.0)}
    assert torch.equal(got.anchor_wh, anchors[[1, 2]])


def _scalar_ciou(a: tuple, b: tuple) -> float:
    """CIoU from its definition, corner by corner."""
    ax1, ay1, ax2, ay2 = a[0] - a[2] / 2, a[1] - a[3] / 2, a[0] + a[2] / 2, a[1] + a[3] / 2
    bx1, by1, bx2, by2 = b[0] - b[2] / 2, b[1] - b[3] / 2, b[0] + b[2] / 2, b[1] + b[3] / 2
    inter = max(0.0, min(ax2, bx2) - max(ax1, bx1)) * max(0.0, min(ay2, by2) - max(ay1, by1))
    iou = inter / (a[2] * a[3] + b[2] * b[3] - inter)
    diag2 = (max(ax2, bx2) - min(ax1, bx1)) ** 2 + (max(ay2, by2) - min(ay1, by1)) ** 2
    dist2 = (a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2
    v = 4 / math.pi**2 * (math.atan(b[2] / b[3]) - math.atan(a[2] / a[3])) ** 2
    alpha = v / (1 - iou + v)
    return iou - dist2 / diag2 - alpha * v


def test_ciou_equals_the_scalar_definition() -> None:
    rng = np.random.default_rng(3)
    a = np.column_stack((rng.uniform(0, 10, (200, 2)), rng.uniform(0.5, 5, (200, 2))))
    b = np.column_stack((a[:, :2] + rng.normal(0, 2, (200, 2)), rng.uniform(0.5, 5, (200, 2))))
    got = ciou(torch.tensor(a), torch.tensor(b)).numpy()
    expected = [_scalar_ciou(tuple(x), tuple(y)) for x, y in zip(a, b, strict=True)]
    assert np.allclose(got, expected, atol=1e-6)
    assert ciou(torch.tensor(a[:1]), torch.tensor(a[:1])).item() == pytest.approx(1.0, abs=1e-6)


def test_the_loss_is_finite_and_pulls_the_assigned_objectness_up() -> None:
    torch.manual_seed(0)
    maps = [torch.zeros((1, 3, 48 // 2**k, 64 // 2**k, 6), requires_grad=True) for k in range(3)]
    loss_fn = YoloLoss(torch.tensor(ANCHORS, dtype=torch.float32), 1, LossWeights())
    targets = torch.tensor([[0, 0, 0.5, 0.5, 0.05, 0.07]])
    loss, parts = loss_fn(maps, targets)
    loss.backward()
    assert torch.isfinite(loss) and parts[0] > 0 and parts[1] > 0 and parts[2] == 0
    p3 = maps[0].grad[0, :, 24, 32, 4]  # the target's own P3 cell
    assert (p3 < 0).any()  # gradient descent raises some anchor's objectness there
    assert maps[0].grad[0, :, 0, 0, 4].min() > 0  # and lowers it far away
