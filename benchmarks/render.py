"""Cost of the camera's render in the default orchard: the simulator's scene as it builds it
(robot first, ground and backdrop last: services/sim/scene.py) against the order it used before
(ground and backdrop first, the robot last), from the nine look poses at every tree's stop.

TinyRenderer draws in the order bodies were made, so the order changes the cost, never the
image: every pair of frames is compared pixel for pixel (depth noise off, so both draw alike).
Mean and median milliseconds per render, the two scenes taking turns; the machine is shared
with other work: compare the columns of one run, not runs.

    python benchmarks/render.py [--world FILE] [--rounds 1]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import description
from cli.world import DEFAULT_WORLD_SEED
from schemas.geometry import Pose2D
from schemas.world import World
from services.harvest.config import HarvestConfig
from services.sim import simulator as simulator_module
from services.sim.appearance import draw_appearance
from services.sim.config import SimConfig
from services.sim.scene import SceneBuilder
from services.sim.simulator import Simulator
from services.sim.worldgen import generate_world


def ground_first(builder: SceneBuilder, world: World, appearance=None):
    """SceneBuilder.build as it was: ground, backdrop, trees, fruits, obstacles."""
    builder.look = draw_appearance(world) if appearance is None else appearance
    builder.scene.appearance = builder.look
    builder._leaves = iter(builder.look.leaves)
    builder._ground(world)
    builder._backdrop(world)
    for tree in world.trees:
        builder._tree(tree)
    with tempfile.TemporaryDirectory(prefix="orchard-skins-") as folder:
        for fruit in world.fruits:
            builder._fruit(fruit, Path(folder))
    for obstacle in world.obstacles:
        builder._obstacle(obstacle)
    return builder.scene


def old_simulator(world: World, config: SimConfig) -> Simulator:
    """A simulator whose scene is made ground first and whose robot comes after it."""
    made = {}
    real_robot, real_build = simulator_module.Robot, SceneBuilder.build

    class MadeAfterTheScene:  # what the simulator holds as its robot until the scene is made
        def __getattr__(self, name):
            return getattr(made["robot"], name)

    def build(builder, world, appearance=None):
        scene = ground_first(builder, world, appearance)
        made["robot"] = real_robot(builder.client, world.robot_start, description.STOW_JOINTS)
        return scene

    simulator_module.Robot = lambda *_: MadeAfterTheScene()
    SceneBuilder.build = build
    try:
        return Simulator(world, config)
    finally:
        simulator_module.Robot, SceneBuilder.build = real_robot, real_build


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", type=Path, help="a world file (default: the default orchard)")
    parser.add_argument("--rounds", type=int, default=1, help="times over every view")
    args = parser.parse_args()
    world = (World.model_validate_json(args.world.read_text()) if args.world
             else generate_world(DEFAULT_WORLD_SEED))
    config = SimConfig(world=world.name, state_file=None)
    config = config.model_copy(update={"camera": config.camera.model_copy(
        update={"depth_noise_per_m2": 0.0})})
    sims = {"before": old_simulator(world, config), "now": Simulator(world, config)}
    looks = HarvestConfig(world=world.name).look_joints
    times: dict[str, list[float]] = {name: [] for name in sims}
    differing = 0
    for _ in range(args.rounds):
        for tree in world.trees:
            stop = tree.nominal_stop
            for joints in looks:
                frames = {}
                for name, sim in sims.items():
                    sim.robot.set_base(Pose2D(x=stop.x, y=stop.y, yaw=stop.yaw))
                    sim.robot.set_arm(np.array(joints))
                    started = time.perf_counter()
                    frames[name], _ = sim.capture()
                    times[name].append(time.perf_counter() - started)
                a, b = frames.values()
                differing += not (np.array_equal(a.rgb, b.rgb)
                                  and np.array_equal(a.depth_m, b.depth_m))
    print(f"{len(times['now'])} renders each of {world.name!r}")
    print(f"{'scene':8s} {'mean ms':>8s} {'median ms':>10s}")
    for name, seconds in times.items():
        print(f"{name:8s} {1e3 * statistics.mean(seconds):8.1f} "
              f"{1e3 * statistics.median(seconds):10.1f}")
    print(f"frames that differ: {differing}")
    for sim in sims.values():
        sim.close()
    return 1 if differing else 0


if __name__ == "__main__":
    raise SystemExit(main())
