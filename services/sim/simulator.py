"""The simulated world, stepped by one thread: base, arm, fruits and the sensors' raw readings.

Not thread-safe, like PyBullet itself: only the sim loop's thread calls it (the node hands
requests from other threads to that loop).
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

import description
from schemas.geometry import Pose2D, Vector3
from schemas.sim import Contact, TrajectoryPoint
from schemas.world import World
from services.sim.bumper import Bumper
from services.sim.camera import Capture
from services.sim.clearance import ContactClearance, RobotReach
from services.sim.config import SimConfig
from services.sim.drive import DiffDrive, WheelOdometry
from services.sim.frames import Transform
from services.sim.fruits import Fruits, JawVolume, Outcome, TrackedFruit
from services.sim.lens import Lens, draw_truth
from services.sim.lidar import LidarCaster, Scan
from services.sim.persist import FruitState, ParentId, SimState, WorldId
from services.sim.robot import Robot
from services.sim.scene import WOOD, SceneBuilder, checkerboard
from services.sim.touch import SoftTouch, Spheres
from services.sim.trajectory import Trajectory, build_trajectory
from services.sim.wind import LEVELS, wind_for
from worldmap.footprint import Contact as FootprintContact
from worldmap.grid import MAP_EDGE

log = logging.getLogger(__name__)
# beyond Bullet's AABB margins (0.04 m): a solid no nearer cannot touch the robot
CONTACT_SEARCH_M = 0.1
FRUIT, FOLIAGE = "fruit", "foliage"  # contacts' kinds besides the solids' (scene.kinds)


@dataclass
class ArmMotion:
    """A timed trajectory being played; `finished` is set (from the loop) once it ended or was
    stopped, so the thread that asked for it can wait."""

    trajectory: Trajectory
    elapsed: float = 0.0
    stopped: bool = False
    finished: threading.Event = field(default_factory=threading.Event)

    @property
    def done(self) -> bool:
        return self.finished.is_set()

    @property
    def progress(self) -> float:
        if self.trajectory.duration <= 0:
            return 1.0
        return min(1.0, self.elapsed / self.trajectory.duration)


class Simulator:
    def __init__(self, world: World, config: SimConfig) -> None:
        self.config = config
        self.client = BulletClient(pybullet.GUI if config.gui else pybullet.DIRECT)
        # the robot first: its links nearest the camera are drawn first (scene.py's build)
        self.robot = Robot(self.client, world.robot_start, description.STOW_JOINTS)
        self.scene = SceneBuilder(self.client).build(world)
        self.drive = DiffDrive(world.robot_start, config.cmd_timeout_s)
        self.bumper = Bumper(world)
        # what the base was stopped at, reported as a contact until it has moved clear of it
        self.base_contact: FootprintContact | None = None
        # a contact lasts while the footprint is within this of it: more than one step's travel
        lim = self.drive.limits
        corner = math.hypot(self.bumper.half_length, self.bumper.half_width)
        self._touch_m = max(0.02, 2 * config.physics_step_s
                            * (lim.max_linear + lim.max_angular * corner))
        # spawned children are fixed by their index: a new stream goes last
        # index 1 was a noisy "localised" truth's, retired (services/localise estimates the
        # pose): still spawned so that the streams after it draw as they did
        odom_seed, _, truth_seed, noise_seed, wind_seed = (
            np.random.SeedSequence(config.seed).spawn(5))
        self._odometry_rng = np.random.default_rng(odom_seed)
        self.odometry = WheelOdometry(config.odom_noise, self._odometry_rng,
                                      wheel_bias=config.odom_wheel_bias)
        # the camera as built: drawn once from the seed; depth noise from a stream of its own
        self.camera_truth = draw_truth(config.camera, np.random.default_rng(truth_seed))
        self.lens = Lens(config.camera, self.camera_truth, np.random.default_rng(noise_seed))
        self.fruits = Fruits(world.fruits, self.scene.fruits)
        self.wind = wind_for(world.fruits, config.wind, int(wind_seed.generate_state(1)[0]))
        self._swayed_at: float | None = None  # the sim time the fruits on the trees were put at
        self.lidar = LidarCaster(self.scene, config.lidar)
        self._clearance = ContactClearance(
            RobotReach(self.client, self.robot.body, self.robot.arm_indices),
            np.array([self.client.getAABB(body) for body in sorted(self.scene.solids)]))
        self.bin_box = description.bin_box()
        self._jaws = JawVolume(description.jaws(), config.jaw_centring_share)
        self._gripper_link = self.robot.links[description.GRIPPER_LINK]
        self._soft = SoftTouch(
            self._clearance.reach,
            Spheres.of(self.scene.leaves, [s.centre for s in self.scene.spheres],
                       [s.radius for s in self.scene.spheres]),
            Spheres.of([self.scene.fruits[f.id] for f in world.fruits],
                       [f.position for f in world.fruits], [f.radius for f in world.fruits]),
            self._fruit_reach_m(), world.robot_start)
        # what the bumper's names are (bumper.py), for the judge
        self._bumped_kinds = {f"{t.id}'s trunk": WOOD for t in world.trees} | {
            f"obstacle {o.id}": o.kind for o in world.obstacles} | {MAP_EDGE: "edge"}
        self._fruit_contacts: list[Contact] = []  # the fruits on the trees it touches now
        # bound once: BulletClient binds its client id anew at every call, a third of the cost
        # of the per-step queries of the links' bounds and the spheres they meet
        self._aabb, self._closest = self.client.getAABB, self.client.getClosestPoints
        self.time = 0.0
        self.arm_motion: ArmMotion | None = None
        self.arm_velocities = np.zeros(len(self.robot.arm_indices))
        # counts every change the camera could see (base, arm, fruits): equal counts, same image
        self.scene_version = 0
        self.board: list[int] = []  # the calibration checkerboard's bodies, when one is placed
        # what each sensor read last, and at which scene_version
        self._still: dict[str, tuple[int, object]] = {}
        self._carried_placed = False  # whether the carried fruits' bodies are where they ride
        self._fruits_version = 0  # counts grasps, releases and restores: fruits that jumped

    def close(self) -> None:
        self.client.disconnect()

    # --- stepping
    def step(self) -> None:
        dt = self.config.physics_step_s
        self._bump(self.drive.step(dt, self.time, self.bumper.blocked))
        self.odometry.step(*self.drive.wheel_speeds, dt)
        self.robot.set_base(self.drive.pose)
        arm_moved = self._advance_arm(dt)
        if self.drive.moving or arm_moved or self.wind is not None:
            self.scene_version += 1
            self._carried_placed = False
        self.time += dt
        if self.drive.moving or arm_moved:
            self._press()

    def _fruit_reach_m(self) -> float:
        """How far from where it hangs a fruit on the tree can be: the wind's sway (and the
        rise it brings, well under 1 cm), and the robot's pushes short of a fall."""
        sway = 0.0 if self.config.wind == "none" else LEVELS[self.config.wind].amplitude_m
        return sway + 0.01 + self.config.push_drop_m

    def _bump(self, hit: FootprintContact | None) -> None:
        """Keep `base_contact` up to date after a drive step that was refused (`hit`) or not."""
        contact = self.base_contact
        if hit is not None:
            if contact is None or contact.what != hit.what:
                log.warning("sim %.2f s: the base stopped at %s", self.time, hit.describe())
            self.base_contact = hit
        elif contact is not None and self.drive.moving and not self.bumper.touches(
                self.drive.pose, contact.what, self._touch_m):
            log.info("sim %.2f s: the base is clear of %s", self.time, contact.what)
            self.base_contact = None

    def _advance_arm(self, dt: float) -> bool:
        """Play the arm's motion on by dt; whether the arm moved."""
        motion = self.arm_motion
        if motion is None or motion.done:
            return False
        motion.elapsed += dt
        finished = motion.elapsed >= motion.trajectory.duration
        positions, velocities = motion.trajectory.sample(motion.elapsed)
        self.arm_velocities = np.zeros_like(positions) if finished else velocities
        self.robot.set_arm(positions, self.arm_velocities)
        if finished:
            motion.finished.set()
        return True

    def _unless_still(self, sensor: str, sense, state: object = None):
        """`sense()`, or what it gave last while what it reads has not changed since: `state`
        where given, else `scene_version`, which counts every move of the base, the arm and the
        fruits (a still robot's readings are what they were: PyBullet answers alike for one
        state)."""
        if not self.config.reuse_still_sensing:
            return sense()
        key = self.scene_version if state is None else state
        last = self._still.get(sensor)
        if last is not None and last[0] == key:
            return last[1]
        reading = sense()
        self._still[sensor] = (key, reading)
        return reading

    def place_bodies(self) -> None:
        """Put PyBullet's robot and the fruits it carries where the simulation has them. The
        steps keep poses in Python and PyBullet is read far less often than they come, so
        whatever reads a body (a render, a contact query, the fruits' truth) calls this first."""
        self.robot.sync()
        self._sway_fruits()
        if self._carried_placed and self.config.reuse_still_sensing:
            return
        self._place_carried_fruits()
        self._carried_placed = True

    def _sway_fruits(self) -> None:
        """Put the fruits still on the trees where the wind has them now (from where they hang
        at rest, so a restore needs nothing more)."""
        if self.wind is None or self._swayed_at == self.time:
            return
        self._swayed_at = self.time
        moved = self.wind.displacement(self.time)
        for fruit, offset in zip(self.fruits.items.values(), moved, strict=True):
            if fruit.state == "on_tree":
                fruit.position = np.array(fruit.fruit.position) + offset + fruit.pushed
                self.client.resetBasePositionAndOrientation(fruit.body, fruit.position.tolist(),
                                                            [0, 0, 0, 1])

    def _place_carried_fruits(self) -> None:
        carriers = self.fruits.carriers()
        if not carriers:
            return
        poses = {name: Transform.from_pose(*self.robot.link_pose(name)) for name in carriers}
        for fruit in self.fruits.follow(poses):
            self.client.resetBasePositionAndOrientation(fruit.body, fruit.position.tolist(),
                                                        [0, 0, 0, 1])

    # --- base
    def command_base(self, linear: float, angular: float) -> None:
        self.drive.command(linear, angular, self.time)

    # --- arm
    def start_arm(self, waypoints: Sequence[Sequence[float] | TrajectoryPoint]) -> ArmMotion:
        """Play waypoints from where the arm is now, rest to rest through each, or at their
        times where they are timed points; replaces any motion in progress. ValueError (the
        reason) for timed points that outrun a joint's velocity limit."""
        trajectory = build_trajectory(self.robot.arm_positions(), waypoints,
                                      np.array(description.arm_max_velocities()),
                                      self.config.arm_accel_limit)
        self.stop_arm()
        self.arm_motion = ArmMotion(trajectory)
        return self.arm_motion

    def stop_arm(self) -> None:
        """Stop where it is (kinematically: at once)."""
        if self.arm_motion is not None and not self.arm_motion.done:
            self.arm_motion.stopped = True
            self.arm_motion.finished.set()
        self.arm_velocities = np.zeros_like(self.arm_velocities)
        self.robot.set_arm(self.robot.arm_positions())
        self.scene_version += 1

    # --- sensors
    def scan(self) -> Scan:
        # the rays see the world and the fruits, not the robot: only the base's pose and the
        # fruits' (a held one rides the arm) change what they meet
        held = self.fruits.holding is not None
        seen_from = (self.drive.pose, self._fruits_version,
                     tuple(self.robot.arm_positions().tolist()) if held else None)
        return self._unless_still("scan", self._cast_scan, seen_from)

    def _cast_scan(self) -> Scan:
        self.place_bodies()  # the carried fruits' positions, which the rays may meet
        return self.lidar.cast(*self.robot.link_pose(description.LIDAR_FRAME),
                               {name: f.position for name, f in self.fruits.items.items()})

    def capture(self, segmentation: bool = False) -> tuple[Capture, Transform]:
        """What the true camera sees, and its true optical frame's pose in `map` (the URDF's
        optical frame moved by the true mount offset): ground truth, for evaluation only. With
        `segmentation`, the body each pixel shows (labels for datasets and evaluation)."""
        self.place_bodies()
        nominal = Transform.from_pose(*self.robot.link_pose(description.CAMERA_OPTICAL_FRAME))
        light = self.scene.appearance.light if self.scene.appearance else None
        return self.lens.render(self.client, nominal, light, segmentation)

    def place_board(self, board: Transform, columns: int, rows: int, square_m: float) -> None:
        """Put a calibration checkerboard in the world (scene.checkerboard), replacing any."""
        self.remove_board()
        self.board = checkerboard(self.client, board.translation, board.quaternion, columns, rows,
                                  square_m)
        self.scene_version += 1

    def remove_board(self) -> bool:
        """Whether there was one."""
        if not self.board:
            return False
        for body in self.board:
            self.client.removeBody(body)
        self.board = []
        self.scene_version += 1
        return True

    def contacts(self) -> list[Contact]:
        """Robot links touching trunks, branches, obstacles, fruits or leaves, and what the base
        was stopped at (`blocked`: a trunk, an obstacle or the map edge) while it is still
        there; each with its kind (scene.kinds, FRUIT, FOLIAGE or edge). Only `blocked` ones
        are sensed (the bumper): the rest is for the judge."""
        found = []
        if self.base_contact is not None:
            hit = self.base_contact
            found.append(Contact(body_a=description.BASE_FRAME, body_b=hit.what,
                                 position=Vector3(x=hit.x, y=hit.y,
                                                  z=description.BASE_LINK_HEIGHT),
                                 normal_force=0.0, penetration_m=0.0, blocked=True,
                                 kind=self._bumped_kinds.get(hit.what, "")))
        return (found + self._unless_still("contacts", self._link_contacts)
                + self._unless_still("foliage", self._foliage_contacts) + self._fruit_contacts)

    @property
    def contact_queries(self) -> int:
        return self._clearance.queries

    @property
    def contact_queries_skipped(self) -> int:
        return self._clearance.skipped

    def _link_contacts(self) -> list[Contact]:
        """Robot links touching or in a trunk, branch or obstacle. Only the solids whose bounds
        come near the robot's are asked, pair by pair: the whole world's collision detection
        cost ~1.3 ms in an orchard, each pair some tens of µs. None is asked at all while the
        robot has not moved across the gap the last query left (clearance.py)."""
        base, arm = self.robot.base, self.robot.arm_positions()
        if not self._clearance.must_query(base, arm):
            return []
        self.robot.sync()  # fruits collide with nothing the robot is: they may wait
        found = []
        for other in self._solids_near_robot(base, arm):
            for point in self.client.getClosestPoints(bodyA=self.robot.body, bodyB=other,
                                                      distance=0.0):
                found.append(self._contact(point, other, self.scene.kinds[other]))
        return found

    def _contact(self, point: tuple, other: int, kind: str) -> Contact:
        """A PyBullet closest point of the robot and `other` as a Contact."""
        return Contact(body_a=self.robot.link_names[point[3]], body_b=self.scene.names[other],
                       position=Vector3(x=point[6][0], y=point[6][1], z=point[6][2]),
                       normal_force=0.0, penetration_m=max(0.0, -point[8]), kind=kind)

    def _solids_near_robot(self, base: Pose2D, arm: np.ndarray) -> list[int]:
        """The trunks, branches and obstacles whose bounds are within CONTACT_SEARCH_M of the
        robot's bounding box (a broadphase query), the robot synced at (base, arm)."""
        boxes = self._link_boxes()
        self._clearance.queried(base, arm, boxes)
        low = boxes[:, 0].min(axis=0) - CONTACT_SEARCH_M
        high = boxes[:, 1].max(axis=0) + CONTACT_SEARCH_M
        near = self.client.getOverlappingObjects(low.tolist(), high.tolist()) or ()
        return sorted({body for body, _ in near if body in self.scene.solids})

    # --- fruits and leaves pressed into
    def _press(self) -> None:
        """After a step that moved the robot: the fruits on the trees its links touch (kept for
        `contacts`), each pushed out of the link it presses into, by the depth along the
        contact's normal; one pushed `push_drop_m` from where it hangs falls. A fruit in the
        jaws' mouth is one the open fingers pass either side of: the gripper link neither
        touches nor pushes it."""
        base, arm = self.robot.base, self.robot.arm_positions()
        self._soft.local(base)
        if not self._soft.fruit_clearance.must_query(base, arm):
            self._fruit_contacts = []
            return
        self._sway_fruits()
        boxes = self._link_boxes()
        self._soft.fruit_clearance.queried(base, arm, boxes)
        on_tree = {f.body: f for f in self.fruits.on_tree() if f.body in self._soft.fruit_bodies}
        pairs = self._soft.pairs(Spheres.of(list(on_tree), [f.position for f in on_tree.values()],
                                            [f.fruit.radius for f in on_tree.values()]),
                                 boxes, self._clearance.reach.links)
        if pairs:
            to_tcp = Transform.from_pose(*self.robot.link_pose(description.TOOL_FRAME)).inverse()
            mouth = {body for body, _ in pairs
                     if self._jaws.in_mouth(to_tcp.apply(on_tree[body].position))}
            pairs = [(body, link) for body, link in pairs
                     if not (link == self._gripper_link and body in mouth)]
        points: dict[int, list] = {}
        for body, link in pairs:
            points.setdefault(body, []).extend(self._closest(self.robot.body, body, 0.0,
                                                             linkIndexA=link))
        self._fruit_contacts = [self._contact(point, body, FRUIT)
                                for body, found in points.items() for point in found]
        for body, found in points.items():
            if found:
                self._push(on_tree[body], min(found, key=lambda p: p[8]))

    def _foliage_contacts(self) -> list[Contact]:
        """Robot links touching leaves (they yield: counted, never stopping anything)."""
        base, arm = self.robot.base, self.robot.arm_positions()
        self._soft.local(base)
        if not self._soft.leaf_clearance.must_query(base, arm):
            return []
        boxes = self._link_boxes()
        self._soft.leaf_clearance.queried(base, arm, boxes)
        return [self._contact(point, leaf, FOLIAGE)
                for leaf, link in self._soft.pairs(self._soft.leaves, boxes,
                                                   self._clearance.reach.links)
                for point in self._closest(self.robot.body, leaf, 0.0, linkIndexA=link)]

    def _link_boxes(self) -> np.ndarray:
        """(links, 2, 3) the AABBs of the robot's links with shapes (`reach.links` order), the
        robot synced."""
        self.robot.sync()
        return np.array([self._aabb(self.robot.body, link)
                         for link in self._clearance.reach.links])

    def _push(self, fruit: TrackedFruit, deepest: tuple) -> None:
        """Out of the link by the depth of its deepest point (the normal points from the fruit
        to the robot); a fall once it is `push_drop_m` from where it hangs."""
        if deepest[8] >= 0:
            return
        step = np.array(deepest[7]) * deepest[8]
        fruit.pushed = fruit.pushed + step
        fruit.position = fruit.position + step
        if np.linalg.norm(fruit.pushed) > self.config.push_drop_m:
            log.info("sim %.2f s: %s knocked off its tree by %s", self.time, fruit.fruit.id,
                     self.robot.link_names[deepest[3]])
            self.fruits.drop(fruit)
        self.client.resetBasePositionAndOrientation(fruit.body, fruit.position.tolist(),
                                                    [0, 0, 0, 1])
        self._fruits_version += 1

    # --- gripper
    def grasp(self) -> Outcome:
        self.place_bodies()
        tcp = Transform.from_pose(*self.robot.link_pose(description.TOOL_FRAME))
        outcome = self.fruits.grasp(tcp, description.TOOL_FRAME, self._jaws)
        self._fruit_contacts = [c for c in self._fruit_contacts if c.body_b != outcome.holding]
        self._fruits_version += 1
        self.scene_version += 1
        return outcome

    def release(self) -> Outcome:
        self.place_bodies()
        tcp = Transform.from_pose(*self.robot.link_pose(description.TOOL_FRAME))
        bin_pose = Transform.from_pose(*self.robot.link_pose(description.BIN_LINK))
        outcome = self.fruits.release(tcp, bin_pose, self.bin_box, description.BIN_LINK)
        for fruit in self.fruits.items.values():
            if fruit.state == "dropped":
                self.client.resetBasePositionAndOrientation(fruit.body, fruit.position.tolist(),
                                                            [0, 0, 0, 1])
        self._place_carried_fruits()  # now: the fruits changed carriers, nothing moved
        self._fruits_version += 1
        self.scene_version += 1
        return outcome

    # --- saved state (services/sim/persist.py)
    def snapshot(self, robot: str, world: WorldId, parent: ParentId | None,
                 saved_at: float) -> SimState:
        self.place_bodies()
        fruits = [FruitState(id=fruit_id, state=f.state,  # type: ignore[arg-type]
                             position=_triple(f.position), carrier=f.carrier,
                             offset=None if f.offset is None else _triple(f.offset))
                  for fruit_id, f in self.fruits.items.items()]
        return SimState(robot=robot, world=world, parent=parent, saved_at=saved_at,
                        sim_time=self.time, base_pose=self.drive.pose,
                        odom_pose=self.odometry.pose,
                        arm_positions=self.robot.arm_positions().tolist(), fruits=fruits,
                        rng={"odometry": self._odometry_rng.bit_generator.state})

    def restore(self, state: SimState, time_ahead_s: float = 0.0) -> None:
        """Put the robot, its odometry and the fruits where `state` has them, at rest, and set
        the clock to its sim time plus `time_ahead_s`. Raises ValueError, changing nothing,
        for a state that does not fit this world."""
        saved = {f.id: f for f in state.fruits}
        if set(saved) != set(self.fruits.items):
            raise ValueError("its fruits are not this world's")
        unknown = {f.carrier for f in state.fruits if f.carrier is not None} - set(self.robot.links)
        if unknown:
            raise ValueError(f"its fruits ride on unknown links {sorted(unknown)}")
        if len([f for f in state.fruits if f.state == "in_gripper"]) > 1:
            raise ValueError("it holds more than one fruit in the gripper")
        self.stop_arm()
        self.time = state.sim_time + time_ahead_s
        self.drive = DiffDrive(state.base_pose, self.config.cmd_timeout_s, self.drive.limits)
        self.base_contact = None
        self.odometry.pose = state.odom_pose
        self.robot.set_base(state.base_pose)
        self.robot.set_arm(state.arm_positions)
        self.fruits.holding = None
        # where the wind had each fruit when it was saved: the rest of its offset, the robot's
        swayed = (self.wind.displacement(state.sim_time) if self.wind is not None
                  else np.zeros((len(self.fruits.items), 3)))
        for (fruit_id, fruit), sway in zip(self.fruits.items.items(), swayed, strict=True):
            s = saved[fruit_id]
            fruit.state, fruit.position, fruit.carrier = s.state, np.array(s.position), s.carrier
            fruit.pushed = (fruit.position - fruit.fruit.position - sway if s.state == "on_tree"
                            else np.zeros(3))
            fruit.offset = None if s.offset is None else np.array(s.offset)
            if s.state == "in_gripper":
                self.fruits.holding = fruit_id
            self.client.resetBasePositionAndOrientation(fruit.body, list(s.position),
                                                        [0, 0, 0, 1])
        self._place_carried_fruits()
        self._carried_placed = True
        self._swayed_at = None
        self._fruit_contacts = []
        if "odometry" in state.rng:
            try:
                self._odometry_rng.bit_generator.state = state.rng["odometry"]
            except (TypeError, ValueError, KeyError):
                log.warning("the saved odometry noise stream does not fit: reseeded")
        self._fruits_version += 1
        self.scene_version += 1


def _triple(values: np.ndarray) -> tuple[float, float, float]:
    return float(values[0]), float(values[1]), float(values[2])
