"""The integration tests that run a simulator in-process share one way to make it: PyBullet in
DIRECT mode, no state file, closed after the test."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from schemas.world import World
from services.sim.config import SimConfig
from services.sim.simulator import Simulator


@pytest.fixture
def make_sim() -> Iterator:
    """Factory: `make_sim(world, **config)` is a Simulator of `world` with SimConfig overrides
    `config` (never a state file); every one made is closed at the end."""
    made: list[Simulator] = []

    def make(world: World, **config) -> Simulator:
        sim = Simulator(world, SimConfig(world="unused", state_file=None, **config))
        made.append(sim)
        return sim

    yield make
    for sim in made:
        sim.close()
