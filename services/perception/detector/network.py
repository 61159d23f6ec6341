"""A YOLOv5n-style detector in plain torch: CSP backbone, SPPF, PAN neck, three anchored heads.

Written from the published architecture (YOLOv5 v6 layout, n size: width 0.25, depth 0.33), not
from its code. The backbone halves the image five times (P1..P5); the neck mixes P3..P5 top-down
then bottom-up; each of P3/P4/P5 (strides 8/16/32) predicts, per cell and per anchor, a box
offset, an objectness and the class scores. `decode` turns those maps into boxes in input pixels
and is what the exported graph ends with.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from services.perception.detector.frame import INPUT_HW

STRIDES = (8, 16, 32)
# YOLOv5's default anchors (w, h in input pixels), three per scale; fruits are 15-100 px round
# boxes at this input size, which P3's and P4's anchors cover.
ANCHORS = (
    ((10, 13), (16, 30), (33, 23)),
    ((30, 61), (62, 45), (59, 119)),
    ((116, 90), (156, 198), (373, 326)),
)
WIDTH_N = 0.25
DEPTH_N = 0.33


class Conv(nn.Module):
    """Convolution, batch norm, SiLU; 'same' padding for odd kernels."""

    def __init__(self, c_in: int, c_out: int, k: int = 1, s: int = 1, p: int | None = None):
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, k, s, k // 2 if p is None else p, bias=False)
        # YOLOv5's batch-norm settings: a slow running average suits small batches
        self.bn = nn.BatchNorm2d(c_out, eps=1e-3, momentum=0.03)
        self.act = nn.SiLU()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.bn(self.conv(x)))


class Bottleneck(nn.Module):
    """1x1 then 3x3 convolution, with a residual connection when `shortcut`."""

    def __init__(self, c: int, shortcut: bool = True):
        super().__init__()
        self.cv1 = Conv(c, c, 1)
        self.cv2 = Conv(c, c, 3)
        self.add = shortcut

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.cv2(self.cv1(x))
        return x + y if self.add else y


class C3(nn.Module):
    """CSP block: half the channels through `n` bottlenecks, half around them, then merged."""

    def __init__(self, c_in: int, c_out: int, n: int = 1, shortcut: bool = True):
        super().__init__()
        hidden = c_out // 2
        self.cv1 = Conv(c_in, hidden, 1)
        self.cv2 = Conv(c_in, hidden, 1)
        self.m = nn.Sequential(*(Bottleneck(hidden, shortcut) for _ in range(n)))
        self.cv3 = Conv(2 * hidden, c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cv3(torch.cat((self.m(self.cv1(x)), self.cv2(x)), 1))


class SPPF(nn.Module):
    """Spatial pyramid pooling, fast: three chained 5x5 max-pools (receptive fields 5, 9, 13)."""

    def __init__(self, c_in: int, c_out: int, k: int = 5):
        super().__init__()
        hidden = c_in // 2
        self.cv1 = Conv(c_in, hidden, 1)
        self.cv2 = Conv(hidden * 4, c_out, 1)
        self.pool = nn.MaxPool2d(k, 1, k // 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.cv1(x)
        y1 = self.pool(x)
        y2 = self.pool(y1)
        return self.cv2(torch.cat((x, y1, y2, self.pool(y2)), 1))


def _channels(c: int, width: float) -> int:
    """YOLOv5's width scaling: a multiple of 8."""
    return max(8, math.ceil(c * width / 8) * 8)


def _depth(n: int, depth: float) -> int:
    return max(round(n * depth), 1)


class Backbone(nn.Module):
    """CSP-Darknet: P3, P4 and the SPPF-pooled P5 features."""

    def __init__(self, width: float, depth: float):
        super().__init__()
        c1, c2, c3, c4, c5 = (_channels(c, width) for c in (64, 128, 256, 512, 1024))
        self.stem = nn.Sequential(
            Conv(3, c1, 6, 2, 2), Conv(c1, c2, 3, 2), C3(c2, c2, _depth(3, depth))
        )
        self.p3 = nn.Sequential(Conv(c2, c3, 3, 2), C3(c3, c3, _depth(6, depth)))
        self.p4 = nn.Sequential(Conv(c3, c4, 3, 2), C3(c4, c4, _depth(9, depth)))
        self.p5 = nn.Sequential(
            Conv(c4, c5, 3, 2), C3(c5, c5, _depth(3, depth)), SPPF(c5, c5)
        )
        self.out_channels = (c3, c4, c5)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        p3 = self.p3(self.stem(x))
        p4 = self.p4(p3)
        return p3, p4, self.p5(p4)


class Neck(nn.Module):
    """PAN: top-down (P5 into P4 into P3), then bottom-up (P3 back to P4 and P5)."""

    def __init__(self, channels: tuple[int, int, int], depth: float):
        super().__init__()
        c3, c4, c5 = channels
        n = _depth(3, depth)
        self.reduce5 = Conv(c5, c4, 1)
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        self.top4 = C3(2 * c4, c4, n, shortcut=False)
        self.reduce4 = Conv(c4, c3, 1)
        self.out3 = C3(2 * c3, c3, n, shortcut=False)
        self.down3 = Conv(c3, c3, 3, 2)
        self.out4 = C3(2 * c3, c4, n, shortcut=False)
        self.down4 = Conv(c4, c4, 3, 2)
        self.out5 = C3(2 * c4, c5, n, shortcut=False)

    def forward(self, feats: tuple[torch.Tensor, ...]) -> tuple[torch.Tensor, ...]:
        p3, p4, p5 = feats
        r5 = self.reduce5(p5)
        r4 = self.reduce4(self.top4(torch.cat((self.up(r5), p4), 1)))
        n3 = self.out3(torch.cat((self.up(r4), p3), 1))
        n4 = self.out4(torch.cat((self.down3(n3), r4), 1))
        n5 = self.out5(torch.cat((self.down4(n4), r5), 1))
        return n3, n4, n5


class Detect(nn.Module):
    """One 1x1 convolution per scale: (x, y, w, h, objectness, classes...) for each anchor."""

    def __init__(self, channels: tuple[int, int, int], num_classes: int):
        super().__init__()
        self.num_anchors = len(ANCHORS[0])
        self.num_outputs = 5 + num_classes
        self.heads = nn.ModuleList(
            nn.Conv2d(c, self.num_anchors * self.num_outputs, 1) for c in channels
        )
        self.register_buffer("anchors", torch.tensor(ANCHORS, dtype=torch.float32))
        self._init_biases(num_classes)

    def _init_biases(self, num_classes: int) -> None:
        # Start objectness near "about 8 objects per image" and classes near 0.6 / nc, as
        # YOLOv5 does: from zero biases the first steps are spent unlearning 0.5 everywhere.
        cells = INPUT_HW[0] * INPUT_HW[1]
        for head, stride in zip(self.heads, STRIDES, strict=True):
            bias = head.bias.view(self.num_anchors, -1)
            with torch.no_grad():
                bias[:, 4] += math.log(8 / (cells / stride**2))
                bias[:, 5:] += math.log(0.6 / max(num_classes - 0.99, 0.01))

    def forward(self, feats: tuple[torch.Tensor, ...]) -> list[torch.Tensor]:
        """Raw maps, one per scale: (B, anchors, H, W, 5 + classes), before any sigmoid."""
        out = []
        for head, x in zip(self.heads, feats, strict=True):
            b, _, h, w = x.shape
            y = head(x).view(b, self.num_anchors, self.num_outputs, h, w)
            out.append(y.permute(0, 1, 3, 4, 2).contiguous())
        return out


class YoloV5(nn.Module):
    """The whole network; `forward` gives the raw maps the loss reads (see `Detect.forward`)."""

    def __init__(self, num_classes: int = 1, width: float = WIDTH_N, depth: float = DEPTH_N):
        super().__init__()
        self.num_classes = num_classes
        self.backbone = Backbone(width, depth)
        self.neck = Neck(self.backbone.out_channels, depth)
        self.detect = Detect(self.backbone.out_channels, num_classes)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        return self.detect(self.neck(self.backbone(x)))


def decode(maps: list[torch.Tensor], anchors: torch.Tensor, num_classes: int) -> torch.Tensor:
    """Raw maps to (B, N, 5): box centre x, y, width, height in input pixels, and score.

    YOLOv5's parameterisation: centre = cell + 2 sigmoid - 0.5 (so a box may sit on a cell's
    edge), size = anchor * (2 sigmoid)^2 (at most 4x the anchor). The score is objectness, times
    the best class probability when there are several classes (with one class, objectness is
    trained to be the fruit score and the class output is not trained).
    """
    out = []
    for m, anchor, stride in zip(maps, anchors.unbind(0), STRIDES, strict=True):
        b, na, h, w, _ = m.shape
        p = m.sigmoid()
        ys, xs = torch.meshgrid(
            torch.arange(h, dtype=p.dtype), torch.arange(w, dtype=p.dtype), indexing="ij"
        )
        grid = torch.stack((xs, ys), -1).view(1, 1, h, w, 2)
        xy = (p[..., :2] * 2 - 0.5 + grid) * stride
        wh = (p[..., 2:4] * 2) ** 2 * anchor.view(1, na, 1, 1, 2)
        score = p[..., 4:5]
        if num_classes > 1:
            score = score * p[..., 5:].amax(-1, keepdim=True)
        out.append(torch.cat((xy, wh, score), -1).view(b, -1, 5))
    return torch.cat(out, 1)


class Decoded(nn.Module):
    """The network followed by `decode`: what is exported and what validation runs."""

    def __init__(self, model: YoloV5):
        super().__init__()
        self.model = model

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return decode(self.model(x), self.model.detect.anchors, self.model.num_classes)
