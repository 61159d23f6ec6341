"""How far the robot may move before a contact query could find a contact.

A contact query (simulator.py) puts the robot into PyBullet, bounds its links and asks the
solids near them for touching points: ~0.2 ms, 25 times a simulated second while anything
moves, though the planners keep the robot clear of trunks, branches and obstacles nearly
always. A link can touch a solid only where their AABBs overlap, and a query leaves each link a
gap: the smallest separation, along some axis, between its AABB and a solid's (solids never
move). The link cannot close it before it has moved that far, and a change of pose moves every
point of link k by at most

    |dxy| + |dyaw| * rho_k + sum_i |dq_i| * L_ik

(a turn by d about an axis moves a point at distance r from it by 2 r sin(|d| / 2) <= r |d|;
rho_k: how far from the base's origin link k reaches in any arm pose; L_ik: how far from arm
joint i's axis, 0 where the joint does not move it). While every link's bound stays under its
gap, the query's answer is known, no contact, without asking PyBullet.

Why it holds for Bullet's bounds, not just the geometry: a link's AABB is the box around a set
of points fixed to the link (its shapes' local boxes or end spheres, widened by the margin), and
that set lies in the AABB, so no point of it is farther from the link's frame origin than the
AABB's farthest corner, in any one pose (the least over a few poses is kept). Those points move
by at most the bound above, so the link's new AABB lies within the old one widened by it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pybullet_utils.bullet_client import BulletClient

import description
from schemas.geometry import Pose2D, wrap_angle

BASE_LINK = -1
_REVOLUTE = 0  # PyBullet's joint type
SAMPLED_POSES = 16  # arm poses (and base turns) whose AABBs bound how far each link reaches


def _corner_distance(box: np.ndarray, origin: np.ndarray) -> float:
    """The farthest corner of an AABB ((2, 3): low, high) from `origin`."""
    return float(np.linalg.norm(np.maximum(np.abs(box[0] - origin),
                                           np.abs(box[1] - origin))))


class RobotReach:
    """rho_k and L_ik (the module's bound) for the links with collision shapes (`links`, PyBullet
    indices), from the URDF's joint offsets and the links' AABBs in a few seeded poses; PyBullet
    holds the robot as it found it afterwards."""

    def __init__(self, client: BulletClient, body: int, arm_indices: Sequence[int],
                 seed: int = 0) -> None:
        joints = description.urdf_joints()
        parent, offset, moving = {}, {}, {}  # by link index: its parent, |joint xyz|, revolute
        for index in range(client.getNumJoints(body)):
            info = client.getJointInfo(body, index)
            parent[index] = info[16]
            offset[index] = math.dist(joints[info[1].decode()].xyz, (0.0, 0.0, 0.0))
            moving[index] = info[2] == _REVOLUTE
        self.links = [link for link in (BASE_LINK, *parent)
                      if client.getCollisionShapeData(body, link)]

        def rigid(link: int) -> bool:  # no moving joint between it and the base
            while link != BASE_LINK:
                if moving[link]:
                    return False
                link = parent[link]
            return True

        def chain(link: int, stop) -> tuple[float, int]:
            """The joint offsets from `link` up to the first ancestor where `stop` holds."""
            length = 0.0
            while not stop(link):
                length += offset[link]
                link = parent[link]
            return length, link

        reach, base_reach, frames, base = self._sampled_reach(client, body, arm_indices, seed,
                                                              rigid, list(parent))
        self.rho = np.zeros(len(self.links))
        self.levers = np.zeros((len(self.links), len(arm_indices)))
        for k, link in enumerate(self.links):
            if rigid(link):
                self.rho[k] = base_reach[link]
                continue
            length, above = chain(link, rigid)
            self.rho[k] = math.dist(base, frames[above]) + length + reach[link]
            for i, joint in enumerate(arm_indices):  # its axis goes through its child's origin
                length, above = chain(link, lambda j, joint=joint: j in (joint, BASE_LINK))
                if above == joint:
                    self.levers[k, i] = length + reach[link]

    def _sampled_reach(self, client: BulletClient, body: int, arm_indices: Sequence[int],
                       seed: int, rigid, all_links: list[int]
                       ) -> tuple[dict, dict, dict, np.ndarray]:
        """Per link, the least over the sampled poses of its AABB's farthest corner from its
        frame origin, and for the links rigid with the base, from the base's origin; the frames'
        origins and the base's in the pose PyBullet held."""
        held_joints = [client.getJointState(body, j)[:2] for j in arm_indices]
        held_base = client.getBasePositionAndOrientation(body)
        base = np.array(held_base[0])
        frames = {link: np.array(client.getLinkState(body, link)[4]) for link in all_links}
        limits = np.array(description.arm_joint_limits())
        rng = np.random.default_rng(seed)
        reach = dict.fromkeys(self.links, math.inf)
        base_reach = dict.fromkeys(self.links, math.inf)
        for _ in range(SAMPLED_POSES):
            yaw = rng.uniform(-math.pi, math.pi)
            client.resetBasePositionAndOrientation(body, base.tolist(),
                                                   [0, 0, math.sin(yaw / 2), math.cos(yaw / 2)])
            for joint, q in zip(arm_indices, rng.uniform(limits[:, 0], limits[:, 1]),
                                strict=True):
                client.resetJointState(body, joint, float(q))
            for link in self.links:
                box = np.array(client.getAABB(body, link))
                origin = (np.array(client.getBasePositionAndOrientation(body)[0])
                          if link == BASE_LINK else np.array(client.getLinkState(body, link)[4]))
                reach[link] = min(reach[link], _corner_distance(box, origin))
                if rigid(link):
                    base_reach[link] = min(base_reach[link], _corner_distance(box, base))
        client.resetBasePositionAndOrientation(body, *held_base)
        for joint, (q, dq) in zip(arm_indices, held_joints, strict=True):
            client.resetJointState(body, joint, q, dq)
        return reach, base_reach, frames, base

    def displacement(self, base_a: Pose2D, arm_a: np.ndarray, base_b: Pose2D,
                     arm_b: np.ndarray) -> np.ndarray:
        """(links,): the farthest any point of each link's bounds can be moved from pose a to
        pose b."""
        return (math.hypot(base_b.x - base_a.x, base_b.y - base_a.y)
                + abs(wrap_angle(base_b.yaw - base_a.yaw)) * self.rho
                + self.levers @ np.abs(np.asarray(arm_b) - arm_a))


class ContactClearance:
    """Whether a contact query is needed now, given the gaps the last one left."""

    def __init__(self, reach: RobotReach, solid_bounds: np.ndarray) -> None:
        """`solid_bounds`: (k, 2, 3) low and high corners of every solid's AABB."""
        self.reach = reach
        self._solids = np.asarray(solid_bounds, float).reshape(-1, 2, 3)
        self._last: tuple[Pose2D, np.ndarray] | None = None
        self._gaps = np.zeros(len(reach.links))
        self.skipped = 0  # queries answered without PyBullet
        self.queries = 0  # and asked of it

    def must_query(self, base: Pose2D, arm: np.ndarray) -> bool:
        if self._last is not None and np.all(
                self.reach.displacement(*self._last, base, arm) < self._gaps):
            self.skipped += 1
            return False
        return True

    def queried(self, base: Pose2D, arm: np.ndarray, link_bounds: np.ndarray) -> None:
        """After a query with the robot at (base, arm) and its links' AABBs (links, 2, 3) in
        `reach.links` order: the gaps, 0 (query again next time) where AABBs overlap."""
        self._last = (base, np.array(arm, float))
        self.queries += 1
        if not len(self._solids):
            self._gaps = np.full(len(self.reach.links), math.inf)
            return
        low, high = link_bounds[:, None, 0], link_bounds[:, None, 1]  # (links, 1, 3)
        # apart along an axis by the larger one-sided gap, and apart by the best axis
        apart = np.maximum(self._solids[None, :, 0] - high, low - self._solids[None, :, 1])
        self._gaps = np.maximum(0.0, apart.max(axis=2).min(axis=1))
