"""The fruits' life: on the tree, in the gripper (following the tcp), harvested into the bin
(riding on the base) or dropped on the ground.

The gripper holds a fruit only where its jaws can close on it: the fruit's centre between the
palm's face and the fingers' tips along the approach axis (tcp z), and within a share of its
radius of that axis (SimConfig.jaw_centring_share says why 0.5). The URDF draws the fingers
closed, 6.6 cm apart, narrower than most fruit; on the way in they stand open, so a fruit whose
centre is between them, ahead of the palm (the jaws' mouth), is one they pass either side of and
may close on, not one they push.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from description import Jaws, UrdfBox
from schemas.world import Fruit
from services.sim.frames import Transform

BIN_DROP_HEIGHT_M = 0.6  # how far above the bin's rim a release still lands in the bin


@dataclass
class TrackedFruit:
    fruit: Fruit
    body: int
    position: np.ndarray
    state: str = "on_tree"
    carrier: str | None = None  # the link it rides on
    offset: np.ndarray | None = None  # its centre in the carrier's frame
    # how far the robot has pushed it from where it hangs (on the tree; the wind sways it more)
    pushed: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class Outcome:
    ok: bool
    holding: str | None
    reason: str = ""  # for the simulator's log: may name fruits
    public: str = ""  # for the gripper's reply: what a contact sensor could tell


def above_bin(point_in_bin: np.ndarray, box: UrdfBox) -> bool:
    """Over the bin's opening and no higher than BIN_DROP_HEIGHT_M above its rim."""
    local = point_in_bin - np.array(box.xyz)
    half = np.array(box.size) / 2
    rim = half[2]
    return bool(abs(local[0]) <= half[0] and abs(local[1]) <= half[1]
                and rim <= local[2] <= rim + BIN_DROP_HEIGHT_M)


@dataclass(frozen=True)
class JawVolume:
    """Where the jaws close on a fruit, in the tcp frame."""

    jaws: Jaws
    share: float  # of the fruit's radius, across the approach axis

    def misses(self, in_tcp: np.ndarray, radius: float) -> str:
        """Why a fruit whose centre is at `in_tcp` is not between the closed jaws ('' if it
        is)."""
        across, along = float(np.hypot(in_tcp[0], in_tcp[1])), float(in_tcp[2])
        if across > self.share * radius:
            return (f"{across:.3f} m off the approach axis (the jaws hold within "
                    f"{self.share * radius:.3f} m)")
        if not self.jaws.palm_z <= along <= self.jaws.tip_z:
            return (f"{along:+.3f} m along the approach axis (the fingers reach "
                    f"{self.jaws.palm_z:+.3f} to {self.jaws.tip_z:+.3f} m)")
        return ""

    def in_mouth(self, in_tcp: np.ndarray) -> bool:
        """Whether the open fingers pass either side of a fruit whose centre is at `in_tcp`:
        ahead of the palm's face, between the fingers' inner faces."""
        return (abs(float(in_tcp[1])) <= self.jaws.gap_m / 2
                and float(in_tcp[2]) >= self.jaws.palm_z)


class Fruits:
    def __init__(self, fruits: list[Fruit], bodies: dict[str, int]) -> None:
        self.items = {f.id: TrackedFruit(f, bodies[f.id], np.array(f.position)) for f in fruits}
        self.holding: str | None = None

    def on_tree(self) -> list[TrackedFruit]:
        return [f for f in self.items.values() if f.state == "on_tree"]

    def grasp(self, tcp: Transform, tcp_link: str, volume: JawVolume) -> Outcome:
        if self.holding is not None:
            return Outcome(False, self.holding, f"already holding {self.holding}",
                           "the gripper already holds something")
        candidates = self.on_tree()
        if not candidates:
            return Outcome(False, None, "no fruit left on the trees", "the gripper closed on "
                           "nothing")
        to_tcp = tcp.inverse()
        local = [to_tcp.apply(f.position) for f in candidates]
        nearest = int(np.argmin([np.linalg.norm(p) for p in local]))
        held = [i for i, p in enumerate(local)
                if not volume.misses(p, candidates[i].fruit.radius)]
        if not held:
            fruit = candidates[nearest]
            why = (f"nearest fruit {fruit.fruit.id} is "
                   f"{volume.misses(local[nearest], fruit.fruit.radius)}")
            return Outcome(False, None, why, "the gripper closed on nothing")
        best = min(held, key=lambda i: float(np.hypot(local[i][0], local[i][1])))
        fruit = candidates[best]
        # closing, the fingers bring its centre onto their mid-plane: it rides there
        self._carry(fruit, "in_gripper", tcp_link, local[best] * np.array([1.0, 0.0, 1.0]))
        self.holding = fruit.fruit.id
        return Outcome(True, self.holding, f"grasped {fruit.fruit.id}", "holding")

    def release(self, tcp: Transform, bin_pose: Transform, box: UrdfBox, bin_link: str
                ) -> Outcome:
        if self.holding is None:
            return Outcome(False, None, "the gripper holds nothing", "the gripper holds nothing")
        fruit = self.items[self.holding]
        self.holding = None
        in_bin = bin_pose.inverse().apply(tcp.translation)
        if above_bin(in_bin, box):
            rest = np.array([in_bin[0], in_bin[1], box.xyz[2] + box.size[2] / 2
                             + fruit.fruit.radius])
            self._carry(fruit, "harvested", bin_link, rest)
            return Outcome(True, None, f"{fruit.fruit.id} harvested", "released")
        self.drop(fruit)
        return Outcome(True, None, f"{fruit.fruit.id} dropped: the tcp was not above the bin",
                       "released")

    @staticmethod
    def drop(fruit: TrackedFruit) -> None:
        """Onto the ground below where it is."""
        fruit.state, fruit.carrier, fruit.offset = "dropped", None, None
        fruit.position = np.array([fruit.position[0], fruit.position[1], fruit.fruit.radius])

    def follow(self, carriers: dict[str, Transform]) -> list[TrackedFruit]:
        """Move every carried fruit with its carrier; returns the fruits whose body must move."""
        moved = []
        for fruit in self.items.values():
            if fruit.carrier is not None and fruit.offset is not None:
                fruit.position = carriers[fruit.carrier].apply(fruit.offset)
                moved.append(fruit)
        return moved

    def carriers(self) -> set[str]:
        return {f.carrier for f in self.items.values() if f.carrier is not None}

    @staticmethod
    def _carry(fruit: TrackedFruit, state: str, link: str, offset: np.ndarray) -> None:
        fruit.state, fruit.carrier, fruit.offset = state, link, offset
