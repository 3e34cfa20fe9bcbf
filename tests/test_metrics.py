"""Run metrics (uuvsim/output/measures.py)."""

import numpy as np
import pytest

from uuvsim.output.measures import min_separation


def test_min_separation_counts_depth_when_it_is_known():
    # Two gliders over the same spot, 2 units apart in depth; a third 1 unit east at V1's depth.
    x = np.array([[0.0, 0.0, 1.0], [0.0, 0.5, 1.0]])
    y = np.zeros((2, 3))
    z = np.array([[0.0, 2.0, 0.0], [0.0, np.nan, 0.0]])  # V2's depth unknown at sample 1
    assert min_separation(x, y) == 0.0  # horizontally they coincide at sample 0
    # in 3-D: sample 0 V1-V2 is 2.0 apart, V1-V3 1.0; sample 1 V2's unknown depth counts as
    # horizontal: V1-V2 0.5
    assert min_separation(x, y, z) == pytest.approx(0.5)
    assert min_separation(x[:1], y[:1], z[:1]) == pytest.approx(1.0)
