"""The model maps' legends and labels speak the parameters' units and the maps' colours."""

from __future__ import annotations

import numpy as np
from graspbo_optimizer.recording_labels import (
    axis_title,
    colormap_srgb,
    physical_text,
)


def test_legend_colours_are_the_colour_maps_ends():
    # matplotlib's viridis runs from (68, 1, 84) to (253, 231, 37); magma from black-ish to
    # (252, 253, 191); plasma from (13, 8, 135) to (240, 249, 33).
    ends = {
        "viridis": [(68, 1, 84), (253, 231, 37)],
        "magma": [(0, 0, 4), (252, 253, 191)],
        "plasma": [(13, 8, 135), (240, 249, 33)],
    }
    for name, (low, high) in ends.items():
        got = colormap_srgb(name, np.array([0.0, 1.0])).astype(int)
        assert np.abs(got[0] - low).max() <= 6, name
        assert np.abs(got[1] - high).max() <= 6, name


def test_ticks_and_hover_text_are_in_millimetres_and_degrees():
    assert axis_title("distance_m", "m") == "distance (mm)"
    assert axis_title("roll_rad", "rad") == "roll (deg)"
    assert physical_text("offset_m", -0.0042, "m") == "offset -4.2 mm"
    assert physical_text("roll_rad", np.pi / 2, "rad") == "roll 90 deg"
