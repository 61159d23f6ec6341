"""Speed of the reachability map, against a naive baseline measured in the same run.

  build:    the full default map (19,602 voxels x 50 orientations = 980,100 poses), wall time
  baseline: one Pinocchio damped-least-squares IK per pose from a single seed (HOME, the
            bent pose of ROBOT.md's checks; q = 0 is a singularity), the classic loop of
            Pinocchio's IK example, on a random subset of poses: per-pose time, share of the
            map's reachable poses it solves, and its time for the whole map over the build time
  query:    scoring a million random points against the map

Prints a table and, with --json, a JSON line. Compare ratios, not absolute figures, between
machines; the machine is shared, so run it when nothing else is busy.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from services.harvest.arm.collision import collision_checker
from services.harvest.arm.kinematics import arm_kinematics, rotation_from_quaternion
from services.harvest.reach.build import build_map
from services.harvest.reach.config import MapConfig
from services.harvest.reach.map_file import ReachabilityMap

NAIVE_ITERATIONS = 200
NAIVE_DAMPING = 1e-6
NAIVE_STEP = 0.5
HOME = np.array([0.0, 0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0])


def naive_ik(target: pin.SE3) -> np.ndarray | None:
    """Pinocchio's textbook DLS on the full 6D pose error, from HOME; None if it fails."""
    kinematics = arm_kinematics()
    model, data = kinematics.model, kinematics.model.createData()
    tcp = model.getFrameId("tcp")
    goal = kinematics.base_in_root * target
    q = HOME.copy()
    for _ in range(NAIVE_ITERATIONS):
        pin.framesForwardKinematics(model, data, q)
        error_pose = data.oMf[tcp].actInv(goal)
        error = pin.log(error_pose).vector
        if np.linalg.norm(error[:3]) < 1e-4 and np.linalg.norm(error[3:]) < np.deg2rad(0.05):
            return q if kinematics.within_limits(q[None])[0] else None
        jacobian = pin.computeFrameJacobian(model, data, q, tcp, pin.LOCAL)
        jacobian = -pin.Jlog6(error_pose.inverse()) @ jacobian
        step = -jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + NAIVE_DAMPING * np.eye(6),
                                             error)
        q = pin.integrate(model, q, step * NAIVE_STEP)
    return None


def naive_baseline(rmap: ReachabilityMap, count: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    reachable = rmap.reachable
    picks = rng.choice(reachable.size, count, replace=False)
    voxel, orientation = np.unravel_index(picks, reachable.shape)
    checker = collision_checker()
    solved = 0
    started = time.perf_counter()
    for v, k in zip(voxel, orientation, strict=True):
        rotation = rotation_from_quaternion(rmap.pose_quaternion[v, k][None].astype(float))[0]
        q = naive_ik(pin.SE3(rotation, rmap.pose_position[v, k].astype(float)))
        if q is not None and reachable[v, k] and checker.collision_free(q[None])[0]:
            solved += 1
    per_pose = (time.perf_counter() - started) / count
    in_map = int(reachable[voxel, orientation].sum())
    return {"poses": count, "per_pose_ms": per_pose * 1e3, "map_reachable": in_map,
            "solved": solved, "solved_share": solved / max(in_map, 1),
            "full_map_s": per_pose * reachable.size}


def query_speed(rmap: ReachabilityMap, count: int, seed: int) -> float:
    grid = rmap.grid
    low = np.asarray(grid.origin) - grid.resolution / 2
    high = low + np.asarray(grid.shape) * grid.resolution
    points = np.random.default_rng(seed).uniform(low, high, (count, 3))
    started = time.perf_counter()
    rmap.query(points)
    return count / (time.perf_counter() - started)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline-poses", type=int, default=600)
    parser.add_argument("--roll", choices=("free", "fixed"), default="free")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    arm_kinematics(), collision_checker()  # URDF parsing is not part of the build's work
    started = time.perf_counter()
    rmap = build_map(MapConfig(roll=args.roll, seed=args.seed))
    build_s = time.perf_counter() - started
    baseline = naive_baseline(rmap, args.baseline_poses, args.seed)
    rate = query_speed(rmap, 1_000_000, args.seed)
    result = {"build_s": round(build_s, 2), "voxels": rmap.voxels, "poses": rmap.poses,
              "reachable_poses": rmap.reachable_poses, "roll": args.roll,
              "baseline": {k: round(v, 4) if isinstance(v, float) else v
                           for k, v in baseline.items()},
              "speedup": round(baseline["full_map_s"] / build_s, 1),
              "query_points_per_s": round(rate)}
    print(f"full map ({rmap.poses} poses, {args.roll} roll): {build_s:.2f} s, "
          f"{rmap.reachable_poses} reachable")
    print(f"naive baseline ({baseline['poses']} poses): {baseline['per_pose_ms']:.2f} ms/pose, "
          f"solved {baseline['solved']}/{baseline['map_reachable']} reachable "
          f"({100 * baseline['solved_share']:.0f} %), full map ~{baseline['full_map_s']:.0f} s")
    print(f"speed-up: {result['speedup']}x; queries: {rate / 1e6:.1f} M points/s")
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
