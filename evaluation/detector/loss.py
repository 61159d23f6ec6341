"""YOLOv5's loss: anchors matched by shape, three cells per target, CIoU, BCE objectness/class.

Targets are rows (image index, class, cx, cy, w, h) with the box normalised to the input image.
On each scale a target goes to every anchor whose width and height are within `anchor_t` times
its own (both ways), and to its own cell plus the two neighbouring cells its centre is nearest
to, which triples the positives and is why decoded centres may move half a cell beyond their own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from services.perception.detector.frame import INPUT_HW
from services.perception.detector.network import STRIDES

# The own cell and its four neighbours, in grid cells; a target uses the own cell and the two
# neighbours on the sides its centre leans to.
_OFFSETS = torch.tensor([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]], dtype=torch.float32) * 0.5
_EPS = 1e-7


@dataclass(frozen=True)
class LossWeights:
    """Gains of the three terms and the matching rule; YOLOv5's defaults (hyp.scratch-low)."""

    box: float = 0.05
    obj: float = 1.0
    cls: float = 0.5
    anchor_t: float = 4.0
    balance: tuple[float, float, float] = (4.0, 1.0, 0.4)  # objectness weight of P3, P4, P5


@dataclass(frozen=True)
class Assigned:
    """Positives of one scale: index tensors into the (B, A, H, W) map and what they should hit."""

    image: torch.Tensor
    anchor: torch.Tensor
    gj: torch.Tensor
    gi: torch.Tensor
    box: torch.Tensor  # (n, 4): centre relative to the cell's corner, w, h, in grid cells
    anchor_wh: torch.Tensor  # (n, 2): the matched anchor, in grid cells
    cls: torch.Tensor


def ciou(box1: torch.Tensor, box2: torch.Tensor) -> torch.Tensor:
    """Complete IoU of matching rows of two (n, 4) centre-x, centre-y, w, h tensors.

    IoU, minus the squared centre distance over the enclosing box's squared diagonal, minus
    alpha * v where v measures the aspect-ratio mismatch (Zheng et al., 2020).
    """
    (x1, y1, w1, h1), (x2, y2, w2, h2) = box1.unbind(-1), box2.unbind(-1)
    left = torch.maximum(x1 - w1 / 2, x2 - w2 / 2)
    right = torch.minimum(x1 + w1 / 2, x2 + w2 / 2)
    top = torch.maximum(y1 - h1 / 2, y2 - h2 / 2)
    bottom = torch.minimum(y1 + h1 / 2, y2 + h2 / 2)
    inter = (right - left).clamp(0) * (bottom - top).clamp(0)
    union = w1 * h1 + w2 * h2 - inter + _EPS
    iou = inter / union
    cw = torch.maximum(x1 + w1 / 2, x2 + w2 / 2) - torch.minimum(x1 - w1 / 2, x2 - w2 / 2)
    ch = torch.maximum(y1 + h1 / 2, y2 + h2 / 2) - torch.minimum(y1 - h1 / 2, y2 - h2 / 2)
    diagonal2 = cw**2 + ch**2 + _EPS
    rho2 = (x2 - x1) ** 2 + (y2 - y1) ** 2
    v = (4 / math.pi**2) * (torch.atan(w2 / (h2 + _EPS)) - torch.atan(w1 / (h1 + _EPS))) ** 2
    with torch.no_grad():
        alpha = v / (v - iou + (1 + _EPS))
    return iou - (rho2 / diagonal2 + v * alpha)


def assign(
    targets: torch.Tensor, anchors: torch.Tensor, grid_hw: tuple[int, int], anchor_t: float
) -> Assigned:
    """The positives of one scale; `anchors` (A, 2) in grid cells, `grid_hw` the map's size."""
    ny, nx = grid_hw
    na, nt = anchors.shape[0], targets.shape[0]
    gain = torch.tensor([1, 1, nx, ny, nx, ny], dtype=targets.dtype)
    t = (targets * gain).unsqueeze(0).expand(na, nt, 6)
    anchor_index = torch.arange(na).view(na, 1).expand(na, nt)
    ratio = t[..., 4:6] / anchors.view(na, 1, 2)
    fits = torch.maximum(ratio, 1 / ratio).amax(-1) < anchor_t
    t, anchor_index = t[fits], anchor_index[fits]
    gxy = t[:, 2:4]
    from_far_side = gain[[2, 3]] - gxy
    # A neighbour is used when the centre is in the half of its cell next to it, and exists
    left_up = ((gxy % 1 < 0.5) & (gxy > 1)).T
    right_down = ((from_far_side % 1 < 0.5) & (from_far_side > 1)).T
    use = torch.stack((torch.ones_like(left_up[0]), *left_up, *right_down))
    t = t.unsqueeze(0).expand(5, -1, -1)[use]
    anchor_index = anchor_index.unsqueeze(0).expand(5, -1)[use]
    offsets = _OFFSETS.view(5, 1, 2).expand(5, gxy.shape[0], 2)[use]
    gxy = t[:, 2:4]
    cell = (gxy - offsets).long()
    gi, gj = cell[:, 0].clamp(0, nx - 1), cell[:, 1].clamp(0, ny - 1)
    return Assigned(
        image=t[:, 0].long(),
        anchor=anchor_index,
        gj=gj,
        gi=gi,
        box=torch.cat((gxy - cell, t[:, 4:6]), 1),
        anchor_wh=anchors[anchor_index],
        cls=t[:, 1].long(),
    )


class YoloLoss(nn.Module):
    """Box (1 - CIoU), objectness (BCE toward the CIoU) and class (BCE) losses, YOLOv5-scaled."""

    def __init__(self, anchors_px: torch.Tensor, num_classes: int, weights: LossWeights):
        super().__init__()
        strides = torch.tensor(STRIDES, dtype=torch.float32).view(-1, 1, 1)
        self.register_buffer("anchors", anchors_px / strides)  # in grid cells of each scale
        self.num_classes = num_classes
        self.w = weights
        self.bce = nn.BCEWithLogitsLoss()
        # YOLOv5 scales the gains for 3 scales, 80 classes and 640x640 cells; keep its balance
        area = INPUT_HW[0] * INPUT_HW[1] / 640**2
        self.gains = (weights.box, weights.obj * area, weights.cls * num_classes / 80)

    def forward(
        self, maps: list[torch.Tensor], targets: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(total loss times batch size, detached (box, obj, cls)); `maps` from `YoloV5`."""
        box = maps[0].new_zeros(())
        obj = maps[0].new_zeros(())
        cls = maps[0].new_zeros(())
        for m, anchors, balance in zip(maps, self.anchors, self.w.balance, strict=True):
            pos = assign(targets, anchors, m.shape[2:4], self.w.anchor_t)
            tobj = torch.zeros(m.shape[:4], dtype=m.dtype)
            if pos.image.numel():
                p = m[pos.image, pos.anchor, pos.gj, pos.gi]
                xy = p[:, :2].sigmoid() * 2 - 0.5
                wh = (p[:, 2:4].sigmoid() * 2) ** 2 * pos.anchor_wh
                iou = ciou(torch.cat((xy, wh), 1), pos.box)
                box = box + (1 - iou).mean()
                # Objectness learns the box's quality; a cell two targets share keeps the better
                flat = ((pos.image * m.shape[1] + pos.anchor) * m.shape[2] + pos.gj) * m.shape[3]
                tobj.view(-1).scatter_reduce_(
                    0, flat + pos.gi, iou.detach().clamp(0).to(m.dtype), reduce="amax"
                )
                if self.num_classes > 1:
                    onehot = torch.zeros_like(p[:, 5:])
                    onehot[torch.arange(len(pos.cls)), pos.cls] = 1.0
                    cls = cls + self.bce(p[:, 5:], onehot)
            obj = obj + self.bce(m[..., 4], tobj) * balance
        parts = torch.stack((box * self.gains[0], obj * self.gains[1], cls * self.gains[2]))
        return parts.sum() * maps[0].shape[0], parts.detach()
