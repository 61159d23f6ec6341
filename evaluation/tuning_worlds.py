"""The world seeds someone looked at to choose a constant, and what each chose.

A figure measured on one of these worlds is not held out: the code was shaped until it did well
there. The list was put together from every seed a test, a README table, a docs page, a dated
result or a commit message names (2026-12-25); add a seed here the day it is first used to
decide anything. New figures meant to be held out use seeds from `FIRST_UNSEEN` up that are
not listed.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

FIRST_UNSEEN = 100  # seeds 100-999: no one has looked at them (1000 up: the detector's)


@dataclass(frozen=True)
class TuningUse:
    seeds: range
    tuned: str  # what was chosen by looking at them
    where: str  # where that is recorded


TUNING_WORLDS: tuple[TuningUse, ...] = (
    TuningUse(range(0, 100), "the near lane's driving line (1.35 m: clear of the farthest leaf, "
              "wood and fruit the generator grew on them)", "services/sim/worldgen.py"),
    TuningUse(range(1, 2), "the station views' look poses and clearance (no path out near a "
              "trunk), the servo's gain (0.8 closed on nothing in wind), the localiser's band",
              "services/harvest/config.py, services/harvest/pick/servo.py, docs/perception.md"),
    TuningUse(range(1, 7), "the acceptance sweep's Tables 1-3, read while the harvest was tuned "
              "after it", "README.md Results, docs/results/2026-12-22-f575b7d.md"),
    TuningUse(range(2, 3), "the pick's limits (interpenetrating fruits), the mission's shape",
              "docs/harvesting.md, docs/results/2026-12-25-*.md"),
    TuningUse(range(3, 5), "the look poses and harvesting from both lanes (what the lane sees "
              "behind the trunk)",
              "services/harvest/config.py, docs/results/2026-12-17-5fa0db8.md"),
    TuningUse(range(5, 6), "the world generator's and appearance's tests",
              "tests/unit/schemas/test_world.py, tests/unit/services/sim/test_appearance.py"),
    TuningUse(range(7, 8), "the detector's threshold, scored in a test",
              "tests/integration/evaluation/test_perception_eval.py"),
    TuningUse(range(11, 12), "the default orchard: the lane's padding, wind, perception, every "
              "harvest table since the start", "README.md, docs/simulation.md, docs/results/"),
    TuningUse(range(14, 15), "the pick's tests and the wind demo's bars (its tree1 has fruit "
              "an arm reaches from the stop)", "tests/unit/services/harvest/pick/conftest.py, "
              "tests/e2e/test_demo_wind.py"),
    TuningUse(range(21, 22), "the weak-evidence rule and its score floor, the servo's "
              "seen-behind-foliage branch", "services/perception/evidence.py, "
              "services/perception/config.py, services/harvest/pick/servo.py"),
    TuningUse(range(22, 23), "the servo's standoff (the detector's scores from close by)",
              "services/harvest/pick/servo.py, docs/results/2026-12-20-541d15b.md"),
    TuningUse(range(23, 24), "the one-lane harvest table read while the localiser's band was "
              "chosen", "docs/results/2026-12-22-8bbcae8.md"),
    TuningUse(range(1000, 1040), "the detector's weights (its training worlds)",
              "docs/perception.md"),
    TuningUse(range(2000, 2008), "the detector's epochs and threshold (its validation worlds)",
              "docs/perception.md"),
)


def tuned_seeds() -> set[int]:
    return {seed for use in TUNING_WORLDS for seed in use.seeds}


def uses_of(seed: int) -> list[str]:
    """What looking at world `seed` chose, each use once."""
    return [use.tuned for use in TUNING_WORLDS if seed in use.seeds]


def not_held_out_note(seeds: Iterable[int]) -> str | None:
    """The sentence a report prints of its tuned seeds; None where every seed is held out."""
    tuned = sorted(set(seeds) & tuned_seeds())
    if not tuned:
        return None
    listed = ", ".join(map(str, tuned))
    one = len(tuned) == 1
    return (f"{'Seed' if one else 'Seeds'} {listed} {'was' if one else 'were'} used for tuning "
            f"(evaluation/tuning_worlds.py): figures on {'it' if one else 'them'} are not held "
            "out.")
