"""Cost of one lidar scan (271 rays of 20 m) in the generated default orchard: the simulator's
analytic caster (services/sim/lidar.py) against PyBullet's rayTestBatch of the same fan, which
the simulator used before, from the poses its test compares them at
(tests/integration/services/sim/test_lidar_caster.py). The robot stands at its start as in the
simulator: the rays' mask leaves its links out, but Bullet's ray test still pays for them.

Median microseconds per scan over --repeats scans per pose, the two taking turns. The machine
is shared with other work: compare the columns of one run, not runs.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import description
from cli.world import DEFAULT_WORLD_SEED
from services.sim.config import LidarConfig
from services.sim.lidar import LidarCaster
from services.sim.robot import Robot
from services.sim.scene import SceneBuilder
from services.sim.worldgen import generate_world
from tests.integration.services.sim.test_lidar_caster import bullet_scan, lidar_poses


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    world = generate_world(DEFAULT_WORLD_SEED)
    client = BulletClient(pybullet.DIRECT)
    scene = SceneBuilder(client).build(world)
    Robot(client, world.robot_start, description.STOW_JOINTS)
    config = LidarConfig()
    caster = LidarCaster(scene, config)
    print(f"{len(scene.names)} bodies and the robot; {config.beams} rays of {config.range_max:g} m")
    print(f"{'pose':26s} {'caster us':>10s} {'rayTestBatch us':>16s}")
    totals = {"caster": [], "bullet": []}
    for name, pose in lidar_poses(world).items():
        for fruit_id, centre in pose.moved_fruits.items():
            client.resetBasePositionAndOrientation(
                scene.fruits[fruit_id], centre.tolist(), [0, 0, 0, 1]
            )
        centres = {f.id: np.array(f.position) for f in world.fruits} | pose.moved_fruits
        times = {"caster": [], "bullet": []}
        for _ in range(args.repeats):
            start = time.perf_counter()
            caster.cast(pose.position, pose.quaternion, centres)
            middle = time.perf_counter()
            bullet_scan(client, config, pose.position, pose.quaternion)
            times["caster"].append(middle - start)
            times["bullet"].append(time.perf_counter() - middle)
        for fruit_id in pose.moved_fruits:
            home = next(f.position for f in world.fruits if f.id == fruit_id)
            client.resetBasePositionAndOrientation(scene.fruits[fruit_id], list(home), [0, 0, 0, 1])
        medians = {k: statistics.median(v) * 1e6 for k, v in times.items()}
        for k in totals:
            totals[k].append(medians[k])
        print(f"{name:26s} {medians['caster']:10.0f} {medians['bullet']:16.0f}")
    print(
        f"{'mean of the poses':26s} {statistics.mean(totals['caster']):10.0f} "
        f"{statistics.mean(totals['bullet']):16.0f}"
    )
    client.disconnect()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
