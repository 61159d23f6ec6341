"""Wind: every fruit hangs on its stem as a damped pendulum, driven by seeded gusts.

The gust a tree feels is a sum of sinusoids (periods drawn in the level's gust band, phases and
directions about the tree's wind direction drawn from the seed). Each fruit answers it as a
linear pendulum of its own length L (natural period 2 pi sqrt(L / g)) with damping ratio
DAMPING: in steady state each gust component comes out scaled by the pendulum's response
|1 / (1 - r^2 + 2 i zeta r)| (r the forcing over the natural frequency) and delayed by its phase.
That makes the motion a closed form of the sim time: the same seed gives the same motion, and a
restarted simulator needs no saved state to go on swaying. The sizes are then scaled so that the
largest a fruit can be from rest is the level's amplitude (times a seeded share of it, since
fruits on stiff spurs move less): docs/simulation.md justifies the levels' figures.

The centre moves on the pendulum's sphere: sideways by the horizontal sway h, up by
L - sqrt(L^2 - h^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from schemas.world import Fruit

WindLevel = Literal["none", "light", "moderate"]
GRAVITY = 9.81
DAMPING = 0.15  # of a fruit on its stem and spur: leaves and fruit in air
COMPONENTS = 4  # gust sinusoids per tree
STEM_LENGTH_M = (0.2, 0.5)  # the effective pendulum: stem plus the spur that bends with it
SHARE = (0.6, 1.0)  # of the level's amplitude, per fruit
SPREAD_RAD = math.radians(30)  # of a gust's direction about the tree's wind direction


@dataclass(frozen=True)
class WindSpec:
    amplitude_m: float  # the most a fruit's centre is from rest, horizontally
    gust_periods_s: tuple[float, float]


LEVELS: dict[str, WindSpec] = {
    "light": WindSpec(0.01, (3.0, 8.0)),
    "moderate": WindSpec(0.03, (1.0, 4.0)),
}


class Wind:
    """The sway of each fruit (in the order given) at any sim time."""

    def __init__(self, fruits: list[Fruit], spec: WindSpec, seed: int) -> None:
        rng = np.random.default_rng(seed)
        trees = sorted({f.tree_id for f in fruits})
        heading = {t: rng.uniform(-math.pi, math.pi) for t in trees}
        gusts = {t: _gusts(rng, spec, heading[t]) for t in trees}
        count = len(fruits)
        self.length = rng.uniform(*STEM_LENGTH_M, count)
        share = rng.uniform(*SHARE, count)
        omega = np.array([gusts[f.tree_id][0] for f in fruits])  # (N, K) rad/s
        weight = np.array([gusts[f.tree_id][1] for f in fruits])
        phase = np.array([gusts[f.tree_id][2] for f in fruits])
        direction = np.array([gusts[f.tree_id][3] for f in fruits])  # (N, K, 2)
        natural = np.sqrt(GRAVITY / self.length)[:, None]
        response = 1.0 / (1.0 - (omega / natural) ** 2 + 2j * DAMPING * omega / natural)
        size = weight * np.abs(response)
        size *= (spec.amplitude_m * share / size.sum(axis=1))[:, None]
        self._omega, self._phase = omega, phase + np.angle(response)
        self._sway = size[:, :, None] * direction  # (N, K, 2) m

    def displacement(self, t: float) -> np.ndarray:
        """(N, 3) each fruit's centre from where it hangs at rest, at sim time t."""
        wave = np.sin(self._omega * t + self._phase)  # (N, K)
        horizontal = np.einsum("nk,nkd->nd", wave, self._sway)
        h2 = np.minimum(np.sum(horizontal ** 2, axis=1), self.length ** 2)
        rise = self.length - np.sqrt(self.length ** 2 - h2)
        return np.column_stack([horizontal, rise])


def wind_for(fruits: list[Fruit], level: WindLevel, seed: int) -> Wind | None:
    """None without wind."""
    return None if level == "none" else Wind(fruits, LEVELS[level], seed)


def _gusts(rng: np.random.Generator, spec: WindSpec, heading: float) -> tuple:
    periods = rng.uniform(*spec.gust_periods_s, COMPONENTS)
    weights = rng.uniform(0.5, 1.0, COMPONENTS)
    phases = rng.uniform(0.0, 2 * math.pi, COMPONENTS)
    angles = heading + rng.uniform(-SPREAD_RAD, SPREAD_RAD, COMPONENTS)
    return (2 * math.pi / periods, weights, phases,
            np.column_stack([np.cos(angles), np.sin(angles)]))
