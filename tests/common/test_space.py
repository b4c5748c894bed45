import os
from pathlib import Path

import numpy as np
import pytest
from graspbo_common.space import (
    MAX_SPACE_FILE_BYTES,
    Parameter,
    ParameterError,
    ParameterSpace,
)


def grasp_space() -> ParameterSpace:
    return ParameterSpace.of(
        [Parameter("distance_m", 0.0, 0.12, "m"), Parameter("offset_m", -0.05, 0.05, "m")]
    )


def test_unit_cube_round_trip() -> None:
    space = grasp_space()
    params = {"distance_m": 0.03, "offset_m": -0.01}
    u = space.to_unit(params)
    assert np.allclose(u, [0.25, 0.4])
    assert space.from_unit(u) == pytest.approx(params)


def test_from_unit_clips_onto_the_bounds() -> None:
    assert grasp_space().from_unit([1.2, -0.1]) == {"distance_m": 0.12, "offset_m": -0.05}


def test_out_of_bounds_value_names_the_parameter_and_its_bounds() -> None:
    with pytest.raises(
        ParameterError, match=r"'offset_m'=0.2 m is outside its bounds \[-0.05, 0.05\]"
    ):
        grasp_space().validate({"distance_m": 0.0, "offset_m": 0.2})


def test_a_value_a_rounding_error_past_a_bound_is_that_bound() -> None:
    import math

    space = ParameterSpace.of([Parameter("distance_m", 0.0, 0.11), Parameter("b", -1.0, 1.0)])
    high = 0.0 + (0.11 - 0.0) * 1.0000000000000002  # what arithmetic gives for the bound
    assert high > 0.11
    assert space.validate({"distance_m": 0.11000000000000001, "b": -1.0 - 2e-16}) == {
        "distance_m": 0.11,
        "b": -1.0,
    }
    assert space.validate({"distance_m": high, "b": 0.0})["distance_m"] == 0.11
    with pytest.raises(ParameterError, match="outside its bounds"):
        space.validate({"distance_m": 0.11 + 8 * math.ulp(0.11), "b": 0.0})
    with pytest.raises(ParameterError, match="outside its bounds"):
        space.validate({"distance_m": 0.1100001, "b": 0.0})


def test_missing_and_unknown_parameters_are_reported() -> None:
    with pytest.raises(ParameterError, match="missing offset_m; unknown roll_rad"):
        grasp_space().validate({"distance_m": 0.0, "roll_rad": 0.1})


@pytest.mark.parametrize(("low", "high"), [(1.0, 1.0), (2.0, 1.0), (0.0, float("inf"))])
def test_bad_bounds_are_rejected(low: float, high: float) -> None:
    with pytest.raises(ParameterError, match="parameter 'x'"):
        Parameter("x", low, high)


def test_space_from_toml(tmp_path) -> None:
    path = tmp_path / "space.toml"
    path.write_text('[parameters.distance_m]\nlow = 0.0\nhigh = 0.1\nunit = "m"\n')
    space = ParameterSpace.from_toml(path)
    assert space.names == ("distance_m",) and space["distance_m"].unit == "m"
    path.write_text("[parameters.x]\nlow = 1\n")
    with pytest.raises(ParameterError, match="lacks 'high'"):
        ParameterSpace.from_toml(path)
    path.write_text("not toml = = =")
    with pytest.raises(ParameterError, match="not valid TOML"):
        ParameterSpace.from_toml(path)


@pytest.mark.timeout(20)
def test_a_space_file_that_is_not_a_regular_file_is_refused_unread(tmp_path: Path) -> None:
    # A FIFO blocks whoever opens it to read, /dev/zero never ends: neither may be read.
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for path in (fifo, Path("/dev/zero")):
        with pytest.raises(ParameterError) as refused:
            ParameterSpace.from_toml(path)
        assert (
            str(refused.value) == f"space file {path} is not a regular file: expected a TOML file"
        )


def test_a_space_file_larger_than_the_cap_is_refused_unread(tmp_path: Path) -> None:
    path = tmp_path / "big.toml"
    with path.open("wb") as f:
        f.truncate(MAX_SPACE_FILE_BYTES + 1)
    with pytest.raises(ParameterError) as refused:
        ParameterSpace.from_toml(path)
    assert str(refused.value) == (
        f"space file {path} is {MAX_SPACE_FILE_BYTES + 1} bytes: expected a TOML file of "
        "at most 1 MiB"
    )
    # Just under the cap it is read.
    path.write_text(
        "# padding\n" * (MAX_SPACE_FILE_BYTES // 11) + "[parameters.x]\nlow = 0\nhigh = 1\n"
    )
    assert ParameterSpace.from_toml(path).names == ("x",)
