"""Training runs end to end, and a few steps on one batch bring the loss down."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import torch

from evaluation.detector.augment import AugmentConfig
from evaluation.detector.data import DetectionSet, collate, train_batches
from evaluation.detector.loss import LossWeights, YoloLoss
from evaluation.detector.train import (
    TrainConfig,
    TrainReport,
    _start,
    learning_rate,
    make_optimizer,
)
from services.perception.detector.network import YoloV5


def test_a_few_steps_on_one_batch_lower_the_loss(disc_dataset: Path) -> None:
    torch.manual_seed(0)
    data = DetectionSet(disc_dataset, "train")
    images, targets = collate([data.load(i) for i in range(4)])
    # In the memory layout training uses: the convolutions are twice as fast in it
    images = images.contiguous(memory_format=torch.channels_last)
    model = YoloV5(num_classes=1).to(memory_format=torch.channels_last)
    loss_fn = YoloLoss(model.detect.anchors, 1, LossWeights())
    optimizer = make_optimizer(model, TrainConfig(lr=0.01))
    losses = []
    for _ in range(6):
        loss, _ = loss_fn(model(images), targets)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert losses[-1] < 0.9 * losses[0] and max(losses[-3:]) < min(losses[:3]), losses


def test_train_writes_the_best_weights_the_onnx_model_and_its_card(trained: TrainReport) -> None:
    assert [r.epoch for r in trained.epochs] == [0] and trained.best_epoch == 0
    assert np.isfinite([trained.epochs[0].box, trained.epochs[0].obj]).all()
    out = Path(trained.onnx_path).parent
    assert (out / "best.pt").exists() and Path(trained.onnx_path).stat().st_size > 5e6
    card = json.loads(Path(trained.metadata_path).read_text())
    assert card["input"] == {"height": 384, "width": 512, "camera_wh": [640, 480], "scale": 0.8,
                             "padding": None, "tensor": "images (1, 3, H, W) float32 RGB 0..1"}
    assert card["training"]["config"]["seed"] == 1 and card["params"] == trained.params


def test_batches_are_seeded_per_epoch(disc_dataset: Path) -> None:
    data = DetectionSet(disc_dataset, "train")
    cfg = AugmentConfig()
    first = [b[0] for b in train_batches(data, 4, seed=3, epoch=0, cfg=cfg)]
    again = [b[0] for b in train_batches(data, 4, seed=3, epoch=0, cfg=cfg)]
    later = [b[0] for b in train_batches(data, 4, seed=3, epoch=1, cfg=cfg)]
    assert len(first) == 1 and all(torch.equal(a, b) for a, b in zip(first, again, strict=True))
    assert not torch.equal(first[0], later[0])


def test_the_same_seed_trains_the_same_weights_and_another_seed_others(disc_dataset: Path) -> None:
    """What makes `orchard perception train` reproduce the shipped weights: initial weights,
    batches, augmentation and steps all follow the seed."""
    data = DetectionSet(disc_dataset, "train")

    def weights(seed: int) -> dict[str, torch.Tensor]:
        run = _start(TrainConfig(epochs=2, batch=2, close_mosaic=0, seed=seed), len(data))
        run.train_epoch(data, 0)
        return {k: v.clone() for k, v in run.ema.module.state_dict().items()}

    first, again, other = weights(5), weights(5), weights(6)
    assert all(torch.equal(first[k], again[k]) for k in first)
    assert not all(torch.equal(first[k], other[k]) for k in first)


def test_learning_rate_warms_up_then_decays_to_its_final_fraction() -> None:
    cfg = TrainConfig(lr=0.01, lr_final=0.1)
    rates = [learning_rate(step, 100, 10, cfg) for step in range(100)]
    assert rates[0] == 0.001 and rates[9] == 0.01
    assert all(a >= b for a, b in itertools.pairwise(rates[9:]))
    assert abs(rates[-1] - 0.001) < 1e-5
