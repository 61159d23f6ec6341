"""Speed of the pick's motion pipeline (paper 3.3), against one plan without shortcutting.

For each fruit of the first tree of a generated world, from the tree's nominal stop with the arm
stowed: IK (grasp and pre-grasp, least displacement), ten RRT-Connect plans to the pre-grasp
joints, the shortest kept, shortcut, then timed with TOPP-RA; and in the same run the baseline:
one RRT-Connect plan, timed as it is. Prints the median ms per stage, the joint-space length and
the duration of both (and how long the simulator's rest-to-rest timing would take on the
baseline's waypoints), and with --json a JSON line. Fruits no grasp reaches are listed.

Budget: a pick needs about three such motions (to the fruit, to the bin, back to the next one),
and a whole orchard (about 50 fruits, 30-40 attempted) should spend under a minute of its 3-5
minutes planning: 500 ms for IK and one motion. Exits 1 when the median pipeline takes more than
three times that (the machine is shared: a loaded machine is slower, not a broken pipeline).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import description
from services.harvest.pick.grasp_pose import seed_table, solve_grasp
from services.harvest.pick.motion import MotionSettings, path_length, plan_motion
from services.harvest.pick.scene import PlanningScene, map_to_arm_base, world_obstacles
from services.sim.trajectory import Trajectory
from services.sim.worldgen import generate_world

BUDGET_MS = 500.0
OVER_BUDGET = 3.0
STAGES = ("ik", "plan", "shortcut", "timing", "total")


def _pick(scene: PlanningScene, fruit: np.ndarray, seed: int) -> dict | None:
    start = np.array(description.STOW_JOINTS)
    began = time.perf_counter()
    choice = solve_grasp(scene, fruit, start)
    ik_ms = (time.perf_counter() - began) * 1e3
    if choice is None:
        return None
    settings = MotionSettings(seed=seed, straight_first=False)  # the ten plans, always
    plan = plan_motion(scene, start, choice.pre_grasp, settings)
    baseline = plan_motion(scene, start, choice.pre_grasp,
                           dataclasses.replace(settings, candidates=1), shortcut=False)
    pipeline = {"ik": ik_ms, **plan.timing_ms}
    pipeline["total"] = sum(pipeline.values())
    one = {**baseline.timing_ms, "total": sum(baseline.timing_ms.values())}
    rest_to_rest = Trajectory(baseline.planned, np.array(settings.max_velocities),
                              settings.max_accel).duration
    return {"pipeline_ms": pipeline, "baseline_ms": one,
            "length": path_length(plan.path), "duration": plan.trajectory.duration,
            "waypoints": len(plan.path), "baseline_length": path_length(baseline.planned),
            "baseline_duration": baseline.trajectory.duration,
            "baseline_waypoints": len(baseline.planned), "baseline_rest_to_rest": rest_to_rest}


def _median(rows: list[dict], key: str, stage: str | None = None) -> float:
    values = [row[key][stage] if stage else row[key] for row in rows]
    return round(statistics.median(values), 2)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world-seed", type=int, default=11)
    parser.add_argument("--repeats", type=int, default=3, help="planner seeds per fruit")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    world = generate_world(args.world_seed)
    tree = world.trees[0]
    began = time.perf_counter()
    scene = PlanningScene(world_obstacles(world.trees, world.obstacles, tree.nominal_stop))
    seed_table(scene.kinematics)
    setup_ms = (time.perf_counter() - began) * 1e3
    fruits = [f for f in world.fruits if f.tree_id == tree.id]
    local = map_to_arm_base(np.array([f.position for f in fruits]), tree.nominal_stop)
    rows, unreachable = [], []
    for fruit, position in zip(fruits, local, strict=True):
        for seed in range(args.repeats):
            row = _pick(scene, position, seed)
            if row is None:
                unreachable.append(fruit.id)
                break
            rows.append({"fruit": fruit.id, "seed": seed, **row})
    if not rows:
        print("no fruit of the first tree is reachable")
        return 1
    summary = {
        "world_seed": args.world_seed, "tree": tree.id, "setup_ms": round(setup_ms, 1),
        "obstacles": len(scene.obstacles), "picks": len(rows), "unreachable": unreachable,
        "pipeline_ms": {s: _median(rows, "pipeline_ms", s) for s in STAGES},
        "baseline_ms": {s: _median(rows, "baseline_ms", s) for s in STAGES[1:]},
        **{k: _median(rows, k) for k in ("length", "duration", "waypoints", "baseline_length",
                                         "baseline_duration", "baseline_waypoints",
                                         "baseline_rest_to_rest")},
        "budget_ms": BUDGET_MS}
    _print(summary)
    if args.json:
        print(json.dumps(summary))
    return 1 if summary["pipeline_ms"]["total"] > OVER_BUDGET * BUDGET_MS else 0


def _print(s: dict) -> None:
    print(f"world {s['world_seed']}, {s['tree']} from its nominal stop: {s['obstacles']} "
          f"obstacles, scene and IK seeds {s['setup_ms']} ms once; {s['picks']} picks "
          f"(fruits x seeds); unreachable: {', '.join(s['unreachable']) or 'none'}")
    print(f"{'median ms':>22} " + " ".join(f"{stage:>9}" for stage in STAGES))
    p, b = s["pipeline_ms"], s["baseline_ms"]
    print(f"{'10 plans + shortcut':>22} " + " ".join(f"{p[stage]:>9}" for stage in STAGES))
    print(f"{'1 plan, no shortcut':>22} {'':>9} "
          + " ".join(f"{b[stage]:>9}" for stage in STAGES[1:]))
    print(f"median path: {s['length']} rad, {s['waypoints']} waypoints, {s['duration']} s timed; "
          f"baseline {s['baseline_length']} rad, {s['baseline_waypoints']} waypoints, "
          f"{s['baseline_duration']} s timed ({s['baseline_rest_to_rest']} s rest to rest)")
    print(f"budget {s['budget_ms']} ms per pick (IK + motion); fails above "
          f"{OVER_BUDGET * s['budget_ms']} ms")


if __name__ == "__main__":
    raise SystemExit(main())
