"""The base-placement candidates' footprint test: its correlation and its verdicts."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from services.harvest.placement.candidates import FootprintTest, correlate_counts, row_sides
from services.sim.worldgen import generate_world
from worldmap.grid import grid_from_world


def test_correlated_counts_are_the_sums_under_the_kernel_at_each_cell() -> None:
    rng = np.random.default_rng(3)
    for rows, cols, half in ((9, 14, 1), (30, 21, 4), (7, 7, 3)):
        image = (rng.random((rows, cols)) < 0.3).astype(float)
        kernel = rng.integers(0, 3, (2 * half + 1, 2 * half + 1)).astype(float)
        padded = np.pad(image, half)  # zero beyond the border
        direct = (sliding_window_view(padded, kernel.shape) * kernel).sum(axis=(2, 3))
        np.testing.assert_allclose(correlate_counts(image, kernel), direct, atol=1e-9)


def test_a_cell_marked_free_is_clear_for_every_pose_in_it() -> None:
    world = generate_world(11)
    grid = grid_from_world(world, 0.05)
    yaws = row_sides(world)
    test = FootprintTest(grid, 0.1, yaws)
    rng = np.random.default_rng(5)
    for k, yaw in enumerate(test.yaws):
        rows, cols = np.nonzero(test.free[k, test.pad:-test.pad, test.pad:-test.pad])
        assert 0 < len(rows) < grid.occupied.size  # some free, not all
        # next to the occupied ones: where a wrong kernel or centring would show first
        near = np.argsort(grid.clearance[rows, cols])[:300]
        for row, col in zip(rows[near], cols[near], strict=True):
            x, y = grid.origin_x + (col + rng.random()) * grid.resolution, \
                grid.origin_y + (row + rng.random()) * grid.resolution
            assert test.exact(x, y, float(yaw)), (x, y, yaw)


def test_the_footprint_test_is_built_without_scipy_signal() -> None:
    probe = ("import sys; from services.sim.worldgen import generate_world; "
             "from worldmap.grid import grid_from_world; "
             "from services.harvest.placement.candidates import FootprintTest, row_sides; "
             "w = generate_world(11); FootprintTest(grid_from_world(w, 0.05), 0.1, row_sides(w)); "
             "print('scipy.signal' in sys.modules)")
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            check=True).stdout.split()
    assert loaded == ["False"]
