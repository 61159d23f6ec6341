"""Control quality at the old pace and the new: the navigation follower's tracking and the arm's
timing with the simulator paced at 5x (the old default) and unpaced (the new).

- Follower: `orchard demo --tour` at each pace; from the recording, every base state's distance
  from the path navigation published (cross-track error, RMS and max over the drives), and the
  stops' position and yaw errors from the report.
- Arm: the simulator service in this process (in-memory fabric) plays the same timed trajectory
  at each pace; every joint state sent while it plays is compared with the trajectory at that
  state's sim time (max error, and the worst in ms of motion), and the result's duration with
  the trajectory's.

    python benchmarks/pace.py [--paces 5,0] [--world FILE]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fabric.action import ActionClient  # noqa: E402
from fabric.memory import MemoryTransport  # noqa: E402
from fabric.node import Node  # noqa: E402
from schemas.sim import (  # noqa: E402
    ArmTrajectoryFeedback,
    ArmTrajectoryGoal,
    ArmTrajectoryResult,
    JointState,
    TrajectoryPoint,
)
from services.sim.config import SimConfig  # noqa: E402
from services.sim.node import SimService  # noqa: E402

ARM_START = np.array([0.1, -0.2, -1.5, 0.0, -1.0, 0.3])
ARM_SWING = np.array([0.6, 0.3, -0.4, 0.5, 0.2, -0.8])
ARM_TIMES = np.linspace(0.05, 2.0, 40)


def tour(pace: float, world: Path | None) -> dict:
    with tempfile.TemporaryDirectory(prefix="orchard-pace-") as tmp:
        run = Path(tmp)
        command = [sys.executable, "-m", "cli", "demo", "--tour", "--json", "--run-dir",
                   str(run), "--record", str(run / "tour.mcap"), "--real-time-factor",
                   str(pace)]
        if world is not None:
            command += ["--world", str(world.resolve())]
        started = time.monotonic()
        done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=False)
        wall = time.monotonic() - started
        report = json.loads(done.stdout.strip().splitlines()[-1])
        errors = cross_track_errors(run / "tour.mcap")
    stops = report["stops"]
    return {"wall_s": wall, "reached": f"{report['reached']}/{len(stops)}",
            "cross_track_rms_mm": 1000 * float(np.sqrt(np.mean(errors ** 2))),
            "cross_track_max_mm": 1000 * float(errors.max()),
            "stop_position_mean_mm": 1000 * float(np.mean([s["position_error_m"]
                                                           for s in stops])),
            "stop_yaw_mean_deg": float(np.mean([s["yaw_error_deg"] for s in stops]))}


def cross_track_errors(recording: Path) -> np.ndarray:
    """Each base state's distance from the last path navigation published before it."""
    path: np.ndarray | None = None
    errors = []
    with recording.open("rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages(
                topics=["orchard/husky1/navigation/path", "orchard/husky1/localise/base_state"]):
            data = json.loads(message.data)
            if channel.topic.endswith("path"):
                path = np.array([[p["x"], p["y"]] for p in data["poses"]])
            elif path is not None and len(path) >= 2:
                pose = data["pose"]
                errors.append(_distance_to_polyline(np.array([pose["x"], pose["y"]]), path))
    return np.array(errors)


def _distance_to_polyline(point: np.ndarray, line: np.ndarray) -> float:
    starts, ends = line[:-1], line[1:]
    along = ends - starts
    length2 = np.maximum((along ** 2).sum(axis=1), 1e-12)
    share = np.clip(((point - starts) * along).sum(axis=1) / length2, 0.0, 1.0)
    nearest = starts + share[:, None] * along
    return float(np.min(np.linalg.norm(point - nearest, axis=1)))


def arm_timing(pace: float, world: Path) -> dict:
    transport = MemoryTransport()
    node, client = Node("sim", "bench", transport), Node("client", "bench", transport)
    service = SimService(node, SimConfig(world=str(world), real_time_factor=pace,
                                         state_file=None))
    thread = threading.Thread(target=service.run)
    thread.start()
    try:
        joints: list[JointState] = []
        client.subscribe(client.keys.joint_states, JointState, joints.append)
        arm = ActionClient(client, client.keys.arm, ArmTrajectoryGoal, ArmTrajectoryFeedback,
                           ArmTrajectoryResult)
        arm.send_goal(ArmTrajectoryGoal(points=[TrajectoryPoint(
            positions=ARM_START.tolist())])).result(timeout=60)
        phase = 1 - np.cos(np.pi * ARM_TIMES[:, None] / 2.0)
        speed = np.pi / 2.0 * np.sin(np.pi * ARM_TIMES[:, None] / 2.0)
        q, v = ARM_START + ARM_SWING * phase, ARM_SWING * speed
        points = [TrajectoryPoint(positions=p.tolist(), velocities=dv.tolist(),
                                  time_from_start_s=float(t))
                  for t, p, dv in zip(ARM_TIMES, q, v, strict=True)]
        joints.clear()
        began_wall = time.monotonic()
        result = arm.send_goal(ArmTrajectoryGoal(points=points)).result(timeout=60)
        wall = time.monotonic() - began_wall
        time.sleep(0.2)
        moving = [j for j in joints if np.any(np.abs(j.velocity) > 0)]
        began = moving[0].sim_time - service._config.physics_step_s
        errors = [np.max(np.abs(np.array(j.position) - [
            np.interp(j.sim_time - began, ARM_TIMES, q[:, i]) for i in range(6)]))
            for j in moving]
        peak_speed = float(np.max(np.abs(v)))
    finally:
        node.shutdown.set()
        thread.join(10)
    return {"arm_wall_s": wall, "arm_duration_error_ms": 1000 * abs(
                result.result.duration_s - ARM_TIMES[-1]),
            "arm_joint_error_max_mrad": 1000 * float(max(errors)),
            "arm_error_as_time_ms": 1000 * float(max(errors)) / peak_speed}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paces", default="5,0", help="real-time factors (0: unpaced)")
    parser.add_argument("--world", type=Path, default=None,
                        help="world file (default: the demo's generated one)")
    args = parser.parse_args()
    paces = [float(p) for p in args.paces.split(",")]
    results = {}
    with tempfile.TemporaryDirectory(prefix="orchard-pace-world-") as tmp:
        world = args.world
        if world is None:
            world = Path(tmp) / "world.json"
            subprocess.run([sys.executable, "-m", "cli", "world", "generate", "--seed", "11",
                            "--out", str(world)], cwd=ROOT, check=True, capture_output=True)
        for pace in paces:
            results[pace] = {**tour(pace, args.world), **arm_timing(pace, world)}
    names = [f"{p:g}x" if p > 0 else "unpaced" for p in paces]
    print(f"{'':28}" + "".join(f"{n:>14}" for n in names))
    for row in next(iter(results.values())):
        cells = [results[p][row] for p in paces]
        print(f"{row:28}" + "".join(f"{c:>14.2f}" if isinstance(c, float) else f"{c:>14}"
                                    for c in cells))


if __name__ == "__main__":
    main()
