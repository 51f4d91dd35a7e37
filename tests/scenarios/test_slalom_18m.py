"""slalom-18m: eight cones 18 m apart, constant speed, path follower (seed 001 training data).

Grid: 60 and 80 km/h on mu 0.8 and 1.0. The default point (60 km/h, mu 1)
passes; at 80 km/h the cosine-blend weave needs far more than 1 g (its
knot curvature is 0.046 1/m, i.e. 2.3 g at 80 km/h; the driver's 2 g
curvature limit also trims the entry to ~74 km/h) and the car spins out,
an honest failure that the metrics must report consistently.
"""

from __future__ import annotations

import numpy as np
import pytest

NAME = "slalom-18m"
SPACING_M = 18.0
WEAVE_M = 1.5

from .slalom_checks import *  # noqa: F401,F403  (the shared slalom checks)


def test_default_point_passes(default_run):
    m = default_run.metrics
    assert m["cones_hit"] == 0 and m["passed"] == 1.0
    assert m["max_lateral_deviation_m"] < 0.6
    assert m["peak_abs_beta_rad"] < 0.25
