"""The unit tier: no simulator and no network (what starts PyBullet or opens a Zenoh session
belongs in tests/integration), and one tiny training run, shared: the smoke test, the export
and the runtime tests read it."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import pybullet
import pytest
import zenoh

from tests.unit.evaluation.detector.synthetic import write_dataset

if TYPE_CHECKING:
    from evaluation.detector.train import TrainReport


def _refused(what: str):
    def refuse(*args, **kwargs):
        raise AssertionError(f"a unit test {what}: such a test belongs in tests/integration")
    return refuse


@pytest.fixture(scope="package", autouse=True)
def no_simulator_nor_network() -> Iterator[None]:
    """Every unit test runs with PyBullet's connect and zenoh.open refused. Package scope: set
    before any module or function fixture of a unit test, undone after the last one, so the
    other tiers of the same run are left alone."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(pybullet, "connect", _refused("started PyBullet"))
        patch.setattr(zenoh, "open", _refused("opened a Zenoh session"))
        yield


@pytest.fixture(scope="session")
def disc_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """4 training and 2 validation images of coloured discs on noise."""
    return write_dataset(tmp_path_factory.mktemp("discs"), seed=0, counts={"train": 4, "val": 2})


@pytest.fixture(scope="session")
def trained(disc_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> TrainReport:
    """`train` for one epoch of one step, exported: the cost is the export (about 6 s)."""
    from evaluation.detector.train import TrainConfig, train  # torch: only where a test asks

    config = TrainConfig(epochs=1, batch=4, close_mosaic=0, seed=1)
    return train(disc_dataset, tmp_path_factory.mktemp("run"), config)
