"""ContactClearance's gaps and its decision, against a plain overlap test of widened boxes."""

from __future__ import annotations

import numpy as np

from schemas.geometry import Pose2D
from services.sim.clearance import ContactClearance


class _Reach:
    """Two links; every link moves by the base's distance travelled (a stand-in bound)."""

    links = [0, 1]

    @staticmethod
    def displacement(base_a, arm_a, base_b, arm_b) -> np.ndarray:
        return np.full(2, np.hypot(base_b.x - base_a.x, base_b.y - base_a.y))


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(a[0] <= b[1]) and np.all(b[0] <= a[1]))


def _box(rng: np.random.Generator) -> np.ndarray:
    low = rng.uniform(-1, 1, 3)
    return np.array([low, low + rng.uniform(0.05, 0.5, 3)])


def test_a_links_gap_is_how_far_its_box_widens_before_it_meets_a_solid() -> None:
    rng = np.random.default_rng(2)
    for _ in range(200):
        solids = np.array([_box(rng) for _ in range(4)])
        links = np.array([_box(rng) for _ in range(2)])
        clearance = ContactClearance(_Reach(), solids)
        clearance.queried(Pose2D(x=0, y=0, yaw=0), np.zeros(6), links)
        for link, gap in zip(links, clearance._gaps, strict=True):
            widened = lambda t, box=link: box + np.array([[-t], [t]])  # noqa: E731
            assert not any(_overlap(widened(gap - 1e-6), s) for s in solids) or gap == 0.0
            assert any(_overlap(widened(gap + 1e-6), s) for s in solids)


def test_a_query_is_skipped_only_while_every_link_stays_under_its_gap() -> None:
    solids = np.array([[[1.0, -1.0, 0.0], [2.0, 1.0, 1.0]]])
    links = np.array([[[-0.5, -0.1, 0.0], [0.5, 0.1, 0.5]],  # 0.5 from the solid along x
                      [[-0.1, -0.1, 0.0], [0.1, 0.1, 0.5]]])  # 0.9
    clearance = ContactClearance(_Reach(), solids)
    start = Pose2D(x=0, y=0, yaw=0)
    assert clearance.must_query(start, np.zeros(6))  # nothing queried yet
    clearance.queried(start, np.zeros(6), links)
    assert not clearance.must_query(Pose2D(x=0.49, y=0, yaw=0), np.zeros(6))
    assert clearance.must_query(Pose2D(x=0.5, y=0, yaw=0), np.zeros(6))
    assert clearance.skipped == 1
    touching = links + np.array([0.5, 0, 0])
    clearance.queried(Pose2D(x=0.5, y=0, yaw=0), np.zeros(6), touching)
    assert clearance._gaps[0] == 0.0  # overlapping: every next call queries
    assert clearance.must_query(Pose2D(x=0.5, y=0, yaw=0), np.zeros(6))
