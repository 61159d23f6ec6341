"""One tiny training run, shared: the smoke test, the export and the runtime tests read it."""

from __future__ import annotations

from pathlib import Path

import pytest

from evaluation.detector.train import TrainConfig, TrainReport, train
from tests.unit.evaluation.detector.synthetic import write_dataset


@pytest.fixture(scope="session")
def disc_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 training and 2 validation images of coloured discs on noise."""
    return write_dataset(tmp_path_factory.mktemp("discs"), seed=0, counts={"train": 4, "val": 2})


@pytest.fixture(scope="session")
def trained(disc_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> TrainReport:
    """`train` for one epoch of one step, exported: the cost is the export (about 6 s)."""
    config = TrainConfig(epochs=1, batch=4, close_mosaic=0, seed=1)
    return train(disc_dataset, tmp_path_factory.mktemp("run"), config)
