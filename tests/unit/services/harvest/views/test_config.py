"""The views table's settings reach the planner and the lens each under its own name: every
setting is given a value no other has, and each is read back where it should land."""

from __future__ import annotations

from services.harvest.views.config import ViewConfig


def test_each_setting_reaches_the_planning_under_its_own_name() -> None:
    config = ViewConfig(unseen_opacity=0.25, min_view_gain_voxels=3.0,
                        min_station_gain_voxels=40.0, views_per_station=5, max_view_stations=3,
                        offsets_m=(-0.2, 0.1))
    planning = config.planning()
    assert planning.unseen_opacity == 0.25
    assert planning.min_view_gain == 3.0
    assert planning.min_station_gain == 40.0
    assert planning.views_per_station == 5
    assert planning.max_stations == 3
    assert planning.offsets_m == (-0.2, 0.1)


def test_the_lens_takes_perceptions_range() -> None:
    lens = ViewConfig(max_range_m=1.7).lens()
    assert lens.max_range_m == 1.7
    assert (lens.width, lens.height, lens.fx, lens.cx) == (640, 480, 610.0, 320.0)  # the D435i's
