"""The registry of tuning worlds: what a report says of its seeds, and that the seeds the
documentation names as tuned are listed."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from evaluation.tuning_worlds import FIRST_UNSEEN, not_held_out_note, tuned_seeds, uses_of

ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.parametrize(("seeds", "note"), [
    ([1, 2], "Seeds 1, 2 were used for tuning (evaluation/tuning_worlds.py): figures on them "
             "are not held out."),
    ([22, 150, 151], "Seed 22 was used for tuning (evaluation/tuning_worlds.py): figures on "
                     "it are not held out."),
    ([100, 101, 999], None),
])
def test_a_report_names_its_tuned_seeds(seeds, note) -> None:
    assert not_held_out_note(seeds) == note


def test_the_worlds_the_code_was_shaped_on_are_listed() -> None:
    # the brief's own list: weak evidence and the servo on 21 and 22, look poses on 1, 3 and
    # 4, the demo's 11, the acceptance sweep's 1-6, the detector's training and validation
    assert {1, 2, 3, 4, 5, 6, 11, 21, 22, 23} <= tuned_seeds()
    assert {*range(1000, 1040), *range(2000, 2008)} <= tuned_seeds()
    assert any("weak-evidence" in use for use in uses_of(21))
    assert any("look poses" in use for use in uses_of(3))


def test_no_seed_from_first_unseen_to_the_detectors_is_listed() -> None:
    assert not tuned_seeds() & set(range(FIRST_UNSEEN, 1000))


def test_every_world_the_servo_and_perception_modules_name_is_listed() -> None:
    """A module that says it measured something on world N tuned its constant on N."""
    named = set()
    for path in ("services/harvest/pick/servo.py", "services/perception/evidence.py",
                 "services/perception/config.py", "services/harvest/config.py"):
        text = (ROOT / path).read_text()
        # "world 21", "worlds 3 and 4": the numbers of the phrase, not those after it
        for match in re.finditer(r"worlds? \d+(?: and \d+)?", text):
            named |= {int(n) for n in re.findall(r"\d+", match.group(0))}
    assert named and named <= tuned_seeds(), named - tuned_seeds()
