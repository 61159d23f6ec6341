"""The fruits' life: on the tree, in the gripper (following the tcp), harvested into the bin
(riding on the base) or dropped on the ground."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from description import UrdfBox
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


class Fruits:
    def __init__(self, fruits: list[Fruit], bodies: dict[str, int]) -> None:
        self.items = {f.id: TrackedFruit(f, bodies[f.id], np.array(f.position)) for f in fruits}
        self.holding: str | None = None

    def nearest_on_tree(self, point: np.ndarray) -> tuple[TrackedFruit, float] | None:
        candidates = [f for f in self.items.values() if f.state == "on_tree"]
        if not candidates:
            return None
        distances = [float(np.linalg.norm(f.position - point)) for f in candidates]
        best = int(np.argmin(distances))
        return candidates[best], distances[best]

    def grasp(self, tcp: Transform, tcp_link: str, radius: float) -> Outcome:
        if self.holding is not None:
            return Outcome(False, self.holding, f"already holding {self.holding}",
                           "the gripper already holds something")
        nearest = self.nearest_on_tree(tcp.translation)
        if nearest is None or nearest[1] > radius:
            why = ("no fruit left on the trees" if nearest is None else
                   f"nearest fruit {nearest[0].fruit.id} is {nearest[1]:.3f} m from the tcp "
                   f"(grasp radius {radius:.3f} m)")
            return Outcome(False, None, why, "the gripper closed on nothing")
        fruit = nearest[0]
        self._carry(fruit, "in_gripper", tcp_link, tcp.inverse().apply(fruit.position))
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
        fruit.state, fruit.carrier, fruit.offset = "dropped", None, None
        fruit.position = np.array([fruit.position[0], fruit.position[1], fruit.fruit.radius])
        return Outcome(True, None, f"{fruit.fruit.id} dropped: the tcp was not above the bin",
                       "released")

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
