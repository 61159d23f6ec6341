"""The base placements both tiers' acceptance tests check: three generated worlds, planned by
both methods (the unit tier against the IRM and a brute-force search, the integration tier
against PyBullet's kinematics and contacts on the URDF)."""

from __future__ import annotations

from typing import Any

from services.harvest.placement.fruits_and_stations import FruitTarget
from services.harvest.placement.planner import PlanningMaps, WorldContext, plan_bases
from services.sim.worldgen import generate_world

SEEDS = (1, 2, 3)
METHODS = ("cover", "paper")


def plan_worlds(maps: PlanningMaps) -> dict[int, tuple[Any, list[FruitTarget], dict[str, Any]]]:
    """By seed: the world, its fruits as targets, and the plan of each method."""
    result = {}
    for seed in SEEDS:
        world = generate_world(seed)
        fruits = [FruitTarget(f.id, f.position, f.tree_id) for f in world.fruits]
        context = WorldContext.build(world, maps)
        result[seed] = (world, fruits, {
            method: plan_bases(fruits, world, maps, maps.config.model_copy(
                update={"method": method}), context=context)
            for method in METHODS})
    return result
