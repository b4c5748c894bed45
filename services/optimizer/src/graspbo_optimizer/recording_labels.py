"""How the recording labels things: numbers in the parameters' display units (mm for a
length, degrees for an angle), and the colours of Rerun's colour maps for legends."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "axis_title",
    "colormap_srgb",
    "legend_value",
    "physical_text",
    "tick_label",
    "trial_name",
]


def legend_value(value: float, span: float) -> str:
    """A legend value; one lost in the range's rounding (EI's 1e-300 floor) is 0."""
    return "0" if abs(value) < 1e-9 * max(abs(span), 1e-300) else f"{value:.3g}"


def trial_name(trial: int | None) -> str:
    return "observed" if trial is None else f"trial {trial}"


# The parameters' units as the recording shows them.
DISPLAY_UNIT = {"m": "mm", "rad": "deg"}


def tick_label(value: float, unit: str) -> str:
    """A number in display units: millimetres for a length, degrees for an angle."""
    if unit == "m":
        return f"{1000 * value:.3g}"
    if unit == "rad":
        return f"{math.degrees(value):.3g}"
    return f"{value:.3g}"


def _display_name(name: str) -> str:
    return name.removesuffix("_m").removesuffix("_rad").replace("_", " ")


def axis_title(name: str, unit: str) -> str:
    shown = DISPLAY_UNIT.get(unit, unit)
    return f"{_display_name(name)} ({shown})" if shown else _display_name(name)


def physical_text(name: str, value: float, unit: str) -> str:
    shown = DISPLAY_UNIT.get(unit, unit)
    return f"{_display_name(name)} {tick_label(value, unit)}" + (f" {shown}" if shown else "")


# Rerun's colour maps are these polynomial fits of matplotlib's (CC0, shadertoy WlfXRN),
# evaluated here so that the legend's colours are the map's: c(t) = sum_k C[k] t^k.
_POLYNOMIALS = {
    "viridis": (
        (0.2777273272234177, 0.005407344544966578, 0.3340998053353061),
        (0.1050930431085774, 1.404613529898575, 1.384590162594685),
        (-0.3308618287255563, 0.214847559468213, 0.09509516302823659),
        (-4.634230498983486, -5.799100973351585, -19.33244095627987),
        (6.228269936347081, 14.17993336680509, 56.69055260068105),
        (4.776384997670288, -13.74514537774601, -65.35303263337234),
        (-5.435455855934631, 4.645852612178535, 26.3124352495832),
    ),
    "plasma": (
        (0.05873234392399702, 0.02333670892565664, 0.5433401826748754),
        (2.176514634195958, 0.2383834171260182, 0.7539604599784036),
        (-2.689460476458034, -7.455851135738909, 3.110799939717086),
        (6.130348345893603, 42.3461881477227, -28.51885465332158),
        (-11.10743619062271, -82.66631109428045, 60.13984767418263),
        (10.02306557647065, 71.41361770095349, -54.07218655560067),
        (-3.658713842777788, -22.93153465461149, 18.19190778539828),
    ),
    "magma": (
        (-0.002136485053939582, -0.000749655052795221, -0.005386127855323933),
        (0.2516605407371642, 0.6775232436837668, 2.494026599312351),
        (8.353717279216625, -3.577719514958484, 0.3144679030132573),
        (-27.66873308576866, 14.26473078096533, -13.64921318813922),
        (52.17613981234068, -27.94360607168351, 12.94416944238394),
        (-50.76852536473588, 29.04658282127291, 4.23415299384598),
        (18.65570506591883, -11.48977351997711, -5.601961508734096),
    ),
}


def colormap_srgb(name: str, t: NDArray[np.float64]) -> NDArray[np.uint8]:
    """sRGB colours (m, 3) of the colour map ``name`` at ``t`` in [0, 1]."""
    C = np.asarray(_POLYNOMIALS[name])
    powers = np.clip(t, 0.0, 1.0)[:, None] ** np.arange(C.shape[0])[None, :]
    return (np.clip(powers @ C, 0.0, 1.0) * 255).astype(np.uint8)
