"""A dataset's ignore regions are read beside its labels, in input pixels; a dataset written before
there were any still loads, with none."""

from __future__ import annotations

import numpy as np

from evaluation.detector.data import DetectionSet
from tests.unit.evaluation.detector.synthetic import write_dataset


def test_ignore_regions_are_read_in_input_pixels_and_a_missing_file_means_none(tmp_path) -> None:
    root = write_dataset(tmp_path, seed=0, counts={"val": 2})
    (root / "val" / "ignore").mkdir()
    # 640x480 normalised -> the 512x384 input: centre (320, 240) and 64x48 camera pixels
    (root / "val" / "ignore" / "0000.txt").write_text("0 0.5 0.5 0.1 0.1\n")
    data = DetectionSet(root, "val")
    assert np.allclose(data.ignored[0], [[230.4, 172.8, 281.6, 211.2]])
    assert data.ignored[1].shape == (0, 4)  # no file for the second image
    assert all(len(labels) for labels in data.labels)  # the fruits themselves are unchanged
