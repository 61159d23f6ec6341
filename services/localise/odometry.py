"""The recent wheel odometry, to place a scan in time: a scan's sim time falls between two
odometry messages (10 Hz scans, 25 Hz states), and at 0.8 m/s the nearer of the two can be
1.6 cm off, so the pose at the scan's time is interpolated between them."""

from __future__ import annotations

import bisect
from collections import deque

import numpy as np

from services.localise.particles import wrap


class OdometryTrack:
    def __init__(self, keep: int) -> None:
        self._times: deque[float] = deque(maxlen=keep)
        self._poses: deque[np.ndarray] = deque(maxlen=keep)

    def put(self, sim_time: float, pose: np.ndarray) -> bool:
        """Add one; False (and all before forgotten) where time went back: a restarted
        simulator, whose odometry is not the one kept."""
        restarted = bool(self._times) and sim_time < self._times[-1]
        if restarted:
            self._times.clear()
            self._poses.clear()
        if self._times and sim_time == self._times[-1]:
            self._poses[-1] = pose
        else:
            self._times.append(sim_time)
            self._poses.append(pose)
        return not restarted

    @property
    def newest(self) -> float | None:
        return self._times[-1] if self._times else None

    def at(self, sim_time: float) -> np.ndarray | None:
        """The odometry pose at `sim_time`, interpolated; None outside what is kept (too old,
        or not yet: ask again once a newer message came)."""
        times = self._times
        if not times or not times[0] <= sim_time <= times[-1]:
            return None
        after = bisect.bisect_left(times, sim_time)
        if times[after] == sim_time:
            return self._poses[after]
        t0, t1 = times[after - 1], times[after]
        a, b = self._poses[after - 1], self._poses[after]
        share = (sim_time - t0) / (t1 - t0)
        pose = a + share * (b - a)
        pose[2] = wrap(a[2] + share * wrap(b[2] - a[2]))
        return pose
