"""Training from scratch: seeded, AdamW or SGD with warmup and cosine decay, EMA weights,
validation mAP every epoch, the best epoch kept, exported to ONNX with its metadata.

`train(dataset_dir, out_dir, config)` writes to `out_dir`: `best.pt` (the best epoch's EMA
weights and the config), `fruit_detector.onnx` and `fruit_detector.json` (what the shipped
model's metadata holds). Same seed, data, thread count and torch version give the same weights
(two runs here agreed to every printed digit).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import logging
import math
import time
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

from evaluation.coco import coco_files, coco_map
from evaluation.detector.augment import AugmentConfig
from evaluation.detector.data import (
    DetectionSet,
    eval_batches,
    read_metadata,
    train_batches,
)
from evaluation.detector.loss import LossWeights, YoloLoss
from services.perception.detector.export import export_onnx
from services.perception.detector.frame import CAMERA_WH, INPUT_HW
from services.perception.detector.inference import (
    IOU_THRESHOLD,
    SCORE_THRESHOLD,
    Detector,
    postprocess,
)
from services.perception.detector.network import ANCHORS, STRIDES, Decoded, YoloV5

log = logging.getLogger(__name__)

# Validation as YOLOv5 scores mAP: every box above a very low score, NMS at IoU 0.6
VAL_SCORE = 0.001
VAL_IOU = 0.6
VAL_MAX_DET = 300
VAL_BATCH = 16
ONNX_NAME = "fruit_detector.onnx"


class TrainConfig(BaseModel):
    """Everything that decides the weights (with the data and the thread count)."""

    model_config = ConfigDict(frozen=True)

    epochs: int = 12
    batch: int = 16
    optimizer: Literal["adamw", "sgd"] = "adamw"
    lr: float = 0.002
    lr_final: float = 0.01  # the last step's rate, as a fraction of `lr`
    momentum: float = 0.937  # SGD's momentum, AdamW's beta1
    weight_decay: float = 5e-4
    warmup_epochs: float = 1.0
    grad_clip: float = 10.0
    # The EMA's decay ramps up over about `ema_tau` steps toward `ema_decay`: at the end of the
    # default run (1200 steps) it averages about the last 300
    ema_decay: float = 0.999
    ema_tau: float = 200.0
    close_mosaic: int = 2  # the last epochs train on whole frames, as validation sees them
    seed: int = 0
    threads: int = 2
    augment: AugmentConfig = AugmentConfig()
    loss: LossWeights = LossWeights()


class EpochRecord(BaseModel):
    """One epoch: mean losses, validation of the EMA weights, and its wall time."""

    epoch: int
    box: float
    obj: float
    cls: float
    map50: float
    map50_95: float
    seconds: float


class TrainReport(BaseModel):
    """What `train` did and what it wrote."""

    epochs: list[EpochRecord]
    best_epoch: int
    map50: float
    map50_95: float
    onnx_map50: float
    onnx_map50_95: float
    train_seconds: float  # the whole call: reading, training, validating, exporting
    params: int
    gflops: float
    model_bytes: int
    parity_error: float
    onnx_path: str
    metadata_path: str


class Ema:
    """Exponential moving average of the weights (and batch-norm statistics), YOLOv5's: the
    decay ramps from 0 so the average does not drag the random initialisation along."""

    def __init__(self, model: nn.Module, decay: float, tau: float):
        self.module = copy.deepcopy(model).eval().requires_grad_(False)
        self.decay, self.tau, self.updates = decay, tau, 0

    def update(self, model: nn.Module) -> None:
        self.updates += 1
        d = self.decay * (1 - math.exp(-self.updates / self.tau))
        current = model.state_dict()
        with torch.no_grad():
            for name, value in self.module.state_dict().items():
                if value.dtype.is_floating_point:
                    value.mul_(d).add_(current[name].detach(), alpha=1 - d)
                else:
                    value.copy_(current[name])


def learning_rate(step: int, total: int, warmup: int, cfg: TrainConfig) -> float:
    """Linear warmup over `warmup` steps, then cosine down to `lr * lr_final` at `total`."""
    if step < warmup:
        return cfg.lr * (step + 1) / warmup
    progress = (step - warmup) / max(total - warmup, 1)
    return cfg.lr * (cfg.lr_final + (1 - cfg.lr_final) * 0.5 * (1 + math.cos(math.pi * progress)))


def make_optimizer(model: nn.Module, cfg: TrainConfig) -> torch.optim.Optimizer:
    """Weight decay on convolution weights only, not on biases or batch-norm scales."""
    decay, plain = [], []
    for module in model.modules():
        for name, param in module.named_parameters(recurse=False):
            is_weight = name == "weight" and not isinstance(module, nn.BatchNorm2d)
            (decay if is_weight else plain).append(param)
    groups = [{"params": decay, "weight_decay": cfg.weight_decay},
              {"params": plain, "weight_decay": 0.0}]
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(groups, lr=cfg.lr, momentum=cfg.momentum, nesterov=True)
    return torch.optim.AdamW(groups, lr=cfg.lr, betas=(cfg.momentum, 0.999))


def evaluate(model: YoloV5, data: DetectionSet) -> tuple[float, float]:
    """(mAP50, mAP50-95) of `model` (eager) on a split."""
    decoded = Decoded(model).eval()
    boxes, scores = [], []
    with torch.no_grad():
        for images, _ in eval_batches(data, VAL_BATCH):
            for predictions in decoded(images.contiguous(memory_format=torch.channels_last)):
                b, s = postprocess(predictions.numpy(), VAL_SCORE, VAL_IOU, VAL_MAX_DET)
                boxes.append(b)
                scores.append(s)
    return _map(data, boxes, scores)


def evaluate_onnx(onnx_path: Path, data: DetectionSet, threads: int) -> tuple[float, float]:
    """(mAP50, mAP50-95) of the exported graph in ONNX Runtime, as the service runs it."""
    detector = Detector(onnx_path, VAL_SCORE, VAL_IOU, threads)
    found = [postprocess(detector.predictions(data.load(i)[0]), VAL_SCORE, VAL_IOU, VAL_MAX_DET)
             for i in range(len(data))]
    return _map(data, [b for b, _ in found], [s for _, s in found])


def _map(data: DetectionSet, boxes: list, scores: list) -> tuple[float, float]:
    truth = [labels[:, 1:5] for labels in data.labels]
    return coco_map(*coco_files(truth, data.ignored, boxes, scores, (INPUT_HW[1], INPUT_HW[0])))


def _fitness(map50: float, map50_95: float) -> float:
    # YOLOv5's choice of the best epoch: mostly the strict mAP, so boxes that fit well win
    return 0.1 * map50 + 0.9 * map50_95


@dataclasses.dataclass
class _Run:
    """What one training run carries from step to step."""

    cfg: TrainConfig
    model: YoloV5
    ema: Ema
    optimizer: torch.optim.Optimizer
    loss_fn: YoloLoss
    total_steps: int
    warmup_steps: int
    step: int = 0

    def train_epoch(self, data: DetectionSet, epoch: int) -> list[float]:
        """One pass over the training split; the mean (box, obj, cls) losses."""
        cfg = self.cfg
        augment = cfg.augment
        if epoch >= cfg.epochs - cfg.close_mosaic:
            augment = dataclasses.replace(augment, mosaic=0.0)
        self.model.train()
        parts = []
        for images, targets in train_batches(data, cfg.batch, cfg.seed, epoch, augment):
            rate = learning_rate(self.step, self.total_steps, self.warmup_steps, cfg)
            for group in self.optimizer.param_groups:
                group["lr"] = rate
            maps = self.model(images.contiguous(memory_format=torch.channels_last))
            loss, detached = self.loss_fn(maps, targets)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            nn.utils.clip_grad_norm_(self.model.parameters(), cfg.grad_clip)
            self.optimizer.step()
            self.ema.update(self.model)
            parts.append(detached)
            self.step += 1
        return torch.stack(parts).mean(0).tolist()


def _start(cfg: TrainConfig, train_images: int) -> _Run:
    """Seeded initial weights, optimiser and schedule."""
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    # Channels-last: the convolutions run about twice as fast in it on this CPU
    model = YoloV5(num_classes=1).to(memory_format=torch.channels_last)
    steps = train_images // cfg.batch
    return _Run(
        cfg=cfg, model=model, ema=Ema(model, cfg.ema_decay, cfg.ema_tau),
        optimizer=make_optimizer(model, cfg), loss_fn=YoloLoss(model.detect.anchors, 1, cfg.loss),
        total_steps=cfg.epochs * steps, warmup_steps=max(round(cfg.warmup_epochs * steps), 1),
    )


def train(dataset_dir: Path, out_dir: Path, config: TrainConfig | None = None) -> TrainReport:
    """Train on `dataset_dir`'s train split, pick the best epoch on its val split, export."""
    cfg = config or TrainConfig()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    train_set, val_set = DetectionSet(dataset_dir, "train"), DetectionSet(dataset_dir, "val")
    run = _start(cfg, len(train_set))
    records: list[EpochRecord] = []
    best = (-1.0, 0)
    for epoch in range(cfg.epochs):
        epoch_start = time.perf_counter()
        box, obj, cls = run.train_epoch(train_set, epoch)
        map50, map50_95 = evaluate(run.ema.module, val_set)
        records.append(EpochRecord(epoch=epoch, box=box, obj=obj, cls=cls, map50=map50,
                                   map50_95=map50_95, seconds=time.perf_counter() - epoch_start))
        log.info("epoch %d/%d box %.4f obj %.4f mAP50 %.4f mAP50-95 %.4f (%.0f s)",
                 epoch + 1, cfg.epochs, box, obj, map50, map50_95, records[-1].seconds)
        if _fitness(map50, map50_95) > best[0]:
            best = (_fitness(map50, map50_95), epoch)
            torch.save({"model": run.ema.module.state_dict(), "config": cfg.model_dump(),
                        "epoch": epoch}, out_dir / "best.pt")
    report = _export(out_dir, cfg, records, best[1], val_set)
    report = report.model_copy(update={"train_seconds": time.perf_counter() - started})
    metadata = _metadata(cfg, report, read_metadata(dataset_dir), len(val_set))
    Path(report.metadata_path).write_text(json.dumps(metadata, indent=2) + "\n")
    return report


def _export(
    out_dir: Path, cfg: TrainConfig, records: list[EpochRecord], best_epoch: int,
    val_set: DetectionSet,
) -> TrainReport:
    """Export the best epoch and score the export in ONNX Runtime (`train_seconds` left 0)."""
    model = YoloV5(num_classes=1)
    model.load_state_dict(torch.load(out_dir / "best.pt", weights_only=True)["model"])
    model.eval()
    onnx_path = out_dir / ONNX_NAME
    parity = export_onnx(model, onnx_path)
    onnx_map50, onnx_map50_95 = evaluate_onnx(onnx_path, val_set, cfg.threads)
    best = records[best_epoch]
    return TrainReport(
        epochs=records, best_epoch=best_epoch, map50=best.map50, map50_95=best.map50_95,
        onnx_map50=onnx_map50, onnx_map50_95=onnx_map50_95, train_seconds=0.0,
        params=sum(p.numel() for p in model.parameters()), gflops=_gflops(model),
        model_bytes=onnx_path.stat().st_size, parity_error=parity, onnx_path=str(onnx_path),
        metadata_path=str(onnx_path.with_suffix(".json")),
    )


def _gflops(model: YoloV5) -> float:
    """Multiply-adds times two of one forward pass at the input size, in billions."""
    with FlopCounterMode(display=False) as counter, torch.no_grad():
        model(torch.zeros((1, 3, *INPUT_HW)))
    return counter.get_total_flops() / 1e9


def _metadata(cfg: TrainConfig, report: TrainReport, dataset: dict, val_images: int) -> dict:
    """The model's card: what it takes and gives, how it was trained, how well it did."""
    return {
        "model": ONNX_NAME,
        "classes": ["fruit"],
        "input": {"height": INPUT_HW[0], "width": INPUT_HW[1], "camera_wh": list(CAMERA_WH),
                  "scale": INPUT_HW[1] / CAMERA_WH[0], "padding": None,
                  "tensor": "images (1, 3, H, W) float32 RGB 0..1"},
        "output": "predictions (1, N, 5): box centre x, y, width, height in input pixels, score",
        "score_threshold": SCORE_THRESHOLD,
        "iou_threshold": IOU_THRESHOLD,
        "anchors": ANCHORS,
        "strides": STRIDES,
        "params": report.params,
        "gflops": round(report.gflops, 3),
        "model_bytes": report.model_bytes,
        "onnx_parity_error": report.parity_error,
        "val": {"images": val_images, "map50": report.map50, "map50_95": report.map50_95,
                "onnx_map50": report.onnx_map50, "onnx_map50_95": report.onnx_map50_95,
                "best_epoch": report.best_epoch + 1},
        "training": {"config": cfg.model_dump(mode="json"), "epochs": cfg.epochs,
                     "train_minutes": round(report.train_seconds / 60, 1),
                     "torch": torch.__version__,
                     "history": [r.model_dump() for r in report.epochs]},
        "dataset": dataset,
    }
