"""The paper's grouping (3.6): the group orientation (3.6.3, the principal yaw of a set of base
yaws), and a group formed only of fruits the map's reach test passes at the group's pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.harvest.placement.config import BasePlanConfig
from services.harvest.placement.cover import Proposal
from services.harvest.placement.fruits_and_stations import FruitTarget
from services.harvest.placement.grouping import CandidateCloud, group, principal_yaw
from services.harvest.placement.planner import PlanningMaps, plan_bases
from services.sim.worldgen import generate_world


@pytest.mark.parametrize("centre", [math.pi, -math.pi, math.pi - 0.05, -math.pi + 0.05])
def test_principal_yaw_near_pi_stays_wrapped(centre):
    yaws = np.angle(np.exp(1j * (centre + np.linspace(-0.1, 0.1, 9))))  # straddles +-pi
    yaw = principal_yaw(yaws)
    assert -math.pi <= yaw <= math.pi
    assert abs(np.angle(np.exp(1j * (yaw - centre)))) < 1e-6


# Multi-fruit groups the paper method forms on world seed 1 (measured: 24 on the world of 70
# fruits hung on the wood, 17 on the reach-placed world of 53)
GROUPS_OF_SEED_1 = 24


def test_principal_yaw_of_one_direction_is_that_direction():
    assert principal_yaw(np.full(5, 0.7)) == pytest.approx(0.7)


def _cloud(fruit_yaws: list[float]) -> CandidateCloud:
    """One overlap region: fruit i's candidates a 9 x 9 lattice (3 cm pitch, shifted 1 cm per
    fruit) all at yaw fruit_yaws[i], one side of the row facing yaw 0."""
    lattice = np.stack(np.meshgrid(np.arange(9), np.arange(9)), axis=-1).reshape(-1, 2) * 0.03
    xy = np.concatenate([lattice + 0.01 * i for i in range(len(fruit_yaws))])
    n = len(lattice)
    score = np.random.default_rng(0).uniform(0.5, 1.0, len(xy))
    return CandidateCloud(xy=xy, yaw=np.repeat(fruit_yaws, n), side=np.zeros(len(xy), int),
                          fruit=np.repeat(np.arange(len(fruit_yaws)), n), score=score,
                          facing=np.zeros(len(xy)))


def _yaw_window_reach(fruit_yaws: list[float], half_width: list[float]):
    """A stand-in for the map's reach test: fruit i (its position's x is its index) is reached
    from base yaws within half_width[i] of fruit_yaws[i]."""
    centre, width = np.array(fruit_yaws), np.array(half_width)

    def reachable(base: np.ndarray, facing: np.ndarray, fruit: np.ndarray) -> np.ndarray:
        index = fruit[:, 0].astype(int)
        return np.abs(base[:, 2] - centre[index]) <= width[index]
    return reachable


def _grouped(fruit_yaws: list[float], half_width: list[float]):
    cloud = _cloud(fruit_yaws)
    singles = {i: Proposal((0.0, 0.0, yaw), 0.0, (i,)) for i, yaw in enumerate(fruit_yaws)}
    reachable = _yaw_window_reach(fruit_yaws, half_width)
    positions = np.array([[i, 0.0, 0.0] for i in range(len(fruit_yaws))])
    grouping = group(cloud, BasePlanConfig(), len(fruit_yaws), singles, reachable, positions)
    assert grouping.regions, "the lattices must overlap into a region"
    return grouping, reachable, positions


def test_a_fruit_the_group_pose_cannot_reach_leaves_the_group():
    yaws = [0.0, 0.0, 0.2]
    grouping, reachable, positions = _grouped(yaws, [0.3, 0.3, 0.02])
    groups = [p for p in grouping.proposals if len(p.fruits) > 1]
    assert [sorted(p.fruits) for p in groups] == [[0, 1]]
    assert [p.fruits for p in grouping.proposals if len(p.fruits) == 1] == [(2,)]
    for p in groups:
        n = len(p.fruits)
        assert reachable(np.tile(p.base, (n, 1)), np.full(n, p.facing),
                         positions[list(p.fruits)]).all()


def test_a_group_left_with_one_fruit_is_not_formed():
    grouping, _, _ = _grouped([0.0, 0.2], [0.3, 0.02])
    assert sorted(p.fruits for p in grouping.proposals) == [(0,), (1,)]


def test_every_grouped_fruit_passes_the_maps_reach_test():
    maps = PlanningMaps.load()
    world = generate_world(1)
    fruits = [FruitTarget(f.id, f.position, f.tree_id) for f in world.fruits]
    plan = plan_bases(fruits, world, maps, maps.config.model_copy(update={"method": "paper"}))
    positions = np.array([f.position for f in fruits])
    groups = [p for p in plan.grouping.proposals if len(p.fruits) > 1]
    assert len(groups) == GROUPS_OF_SEED_1  # measured; a change must be explained
    for p in groups:
        n = len(p.fruits)
        assert maps.reach.reachable(np.tile(p.base, (n, 1)), np.full(n, p.facing),
                                    positions[list(p.fruits)]).all(), p
