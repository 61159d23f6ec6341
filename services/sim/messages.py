"""The simulator's state as message fields: what node.py publishes, built without the bus."""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import description
from schemas.base import Time
from schemas.geometry import FrameTransform, Quaternion, Vector3
from schemas.sim import ARM_JOINTS, FruitTruth
from services.sim.frames import Transform, joint_origin, quaternion_product
from services.sim.lidar import Scan
from services.sim.simulator import Simulator

MAP, ODOM = "map", "odom"


def frame_transform(parent: str, child: str, transform: Transform, stamp: Time) -> FrameTransform:
    t, q = transform.translation, transform.quaternion
    return FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                          translation=Vector3(x=t[0], y=t[1], z=t[2]),
                          rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))


def static_transforms(stamp: Time) -> list[FrameTransform]:
    """Every fixed joint of the URDF (tf_static, as robot_state_publisher would send it)."""
    return [frame_transform(j.parent, j.child, joint_origin(j), stamp)
            for j in description.urdf_joints().values() if j.type == "fixed"]


def base_transforms(sim: Simulator, stamp: Time) -> list[FrameTransform]:
    """odom -> base_link, from wheel odometry (map -> odom is the localiser's)."""
    odom_to_base = Transform.planar(sim.odometry.pose, description.BASE_LINK_HEIGHT)
    return [frame_transform(ODOM, description.BASE_FRAME, odom_to_base, stamp)]


def arm_transforms(positions: list[float], stamp: Time) -> list[dict[str, Any]]:
    """Each arm joint's, parent link to child link, as FrameTransform fields. The arm moves at
    every state while it plays a motion: a revolute joint's rotation is its origin's quaternion
    times the turn about its axis, composed here in floats, and pydantic validates the fields in
    one pass (pydantic models built one by one, through 3x3 matrices, cost ~0.27 ms a message)."""
    out = []
    for (parent, child, translation, origin, axis), angle in zip(_arm_joints(), positions,
                                                                  strict=True):
        s, c = math.sin(angle / 2), math.cos(angle / 2)
        x, y, z, w = quaternion_product(origin, (axis[0] * s, axis[1] * s, axis[2] * s, c))
        out.append({"timestamp": stamp, "parent_frame_id": parent, "child_frame_id": child,
                    "translation": translation, "rotation": {"x": x, "y": y, "z": z, "w": w}})
    return out


@cache
def _arm_joints() -> tuple[tuple[str, str, dict[str, float], tuple[float, ...],
                                 tuple[float, ...]], ...]:
    """Per arm joint: parent, child, the origin's translation and quaternion, the unit axis."""
    joints = description.urdf_joints()
    out = []
    for name in ARM_JOINTS:
        joint = joints[name]
        origin = joint_origin(joint)
        x, y, z = origin.translation.tolist()
        norm = math.sqrt(sum(a * a for a in joint.axis))
        out.append((joint.parent, joint.child, {"x": x, "y": y, "z": z},
                    tuple(origin.quaternion.tolist()), tuple(a / norm for a in joint.axis)))
    return tuple(out)


def base_truth(sim: Simulator) -> dict[str, Any]:
    """The base's true pose and velocity: for the evaluation channel alone."""
    return {"sim_time": sim.time, "pose": sim.drive.pose, "velocity": sim.drive.twist}


def odometry(sim: Simulator) -> dict[str, Any]:
    return {"sim_time": sim.time, "pose": sim.odometry.pose, "twist": sim.odometry.twist}


def joint_state(sim: Simulator) -> dict[str, Any]:
    return {"sim_time": sim.time, "name": list(ARM_JOINTS),
            "position": sim.robot.arm_positions().tolist(),
            "velocity": sim.arm_velocities.tolist()}


def laser_scan(sim: Simulator, scan: Scan) -> dict[str, Any]:
    lidar = sim.config.lidar
    return {"sim_time": sim.time, "frame_id": description.LIDAR_FRAME,
            "angle_min": float(scan.angles[0]), "angle_max": float(scan.angles[-1]),
            "angle_increment": scan.increment, "range_min": lidar.range_min,
            "range_max": lidar.range_max, "ranges": scan.ranges.round(4).tolist()}


def ground_truth(sim: Simulator) -> dict[str, Any]:
    sim.place_bodies()  # the carried fruits' positions are brought up to date
    fruits = [FruitTruth(id=f.fruit.id, tree_id=f.fruit.tree_id,
                         position=Vector3(x=f.position[0], y=f.position[1], z=f.position[2]),
                         radius=f.fruit.radius, state=f.state)  # type: ignore[arg-type]
              for f in sim.fruits.items.values()]
    return {"sim_time": sim.time, "fruits": fruits}
