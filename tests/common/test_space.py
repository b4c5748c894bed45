import numpy as np
import pytest
from graspbo_common.space import Parameter, ParameterError, ParameterSpace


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
