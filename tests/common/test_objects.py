"""The object catalogue and its grasp spaces (NumPy only: what the optimiser imports)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from graspbo_common.objects import (
    OBJECT_NAMES,
    REACH_M,
    UnknownObjectError,
    grasp_space,
    object_bounds,
)
from graspbo_common.space import ParameterError


def test_the_paper_has_seven_objects() -> None:
    assert OBJECT_NAMES == (
        "sphere",
        "wine_glass",
        "cylinder",
        "mug",
        "cuboid",
        "rotated_cuboid",
        "star_prism",
    )


def test_unknown_object_lists_the_expected_names() -> None:
    with pytest.raises(UnknownObjectError) as info:
        grasp_space("cup")
    assert str(info.value) == (
        "unknown object 'cup': expected one of sphere, wine_glass, cylinder, mug, cuboid, "
        "rotated_cuboid, star_prism, mug_side"
    )


def test_one_and_two_dimensional_spaces_are_the_papers() -> None:
    assert grasp_space("mug", 1).names == ("distance_m",)
    assert grasp_space("mug", 2).names == ("distance_m", "offset_m")
    assert grasp_space("mug", ["distance_m", "spread_rad"]).names == ("distance_m", "spread_rad")


@pytest.mark.parametrize("name", OBJECT_NAMES)
def test_bounds_reach_past_the_object_and_the_hand(name: str) -> None:
    space = grasp_space(name, 2)
    lo, hi = object_bounds(__import__("graspbo_common.objects").objects.OBJECTS[name])
    assert space["distance_m"].low == 0.0
    assert space["distance_m"].high > REACH_M  # the far end is out of reach
    assert space["offset_m"].low < lo[2] - 0.04
    assert space["offset_m"].high > hi[2] + 0.04


def test_unknown_parameter_and_bad_dims_are_parameter_errors() -> None:
    with pytest.raises(ParameterError, match="unknown grasp parameter 'twist_rad'"):
        grasp_space("mug", ["distance_m", "twist_rad"])
    with pytest.raises(ParameterError, match="dims=3"):
        grasp_space("mug", 3)


def test_catalogue_imports_without_the_simulator() -> None:
    code = (
        "import sys, graspbo_common.objects as o; o.grasp_space('mug');"
        "bad = [m for m in ('pybullet', 'trimesh', 'graspbo_worker') if m in sys.modules];"
        "sys.exit(1 if bad else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_mug_side_is_the_mug_with_its_handle_turned_beside_the_closing_plane() -> None:
    from graspbo_common.objects import OBJECT_NAMES, OBJECTS, Mug

    mug, side = OBJECTS["mug"], OBJECTS["mug_side"]
    assert isinstance(mug, Mug) and isinstance(side, Mug)
    assert mug.handle_direction() == pytest.approx([-1.0, 0.0, 0.0])  # towards the hand
    assert side.handle_direction() == pytest.approx([0.0, 1.0, 0.0])
    assert "mug_side" not in OBJECT_NAMES  # not one of the paper's seven


def test_an_unknown_hand_names_the_hands() -> None:
    from graspbo_common.hands import UnknownHandError

    with pytest.raises(UnknownHandError, match="unknown hand 'robotiq': expected one of barrett"):
        grasp_space("mug", 2, hand="robotiq")


def test_the_space_is_sized_by_the_hand() -> None:
    from graspbo_common.hands import HANDS

    barrett = HANDS["barrett"]
    space = grasp_space("mug", ["distance_m", "offset_m"], hand="barrett")
    lo, _ = object_bounds(__import__("graspbo_common.objects").objects.OBJECTS["mug"])
    assert space["distance_m"].high == round(barrett.reach_m + 0.005, 4)
    assert space["offset_m"].low == round(float(lo[2]) - barrett.half_width_m - 0.01, 4)
