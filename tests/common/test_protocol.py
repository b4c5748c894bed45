import numpy as np
import pytest
from graspbo_common import keys
from graspbo_common.protocol import (
    MAX_SPACE_PARAMETERS,
    PROTOCOL_VERSION,
    GraspData,
    ObjectiveSpec,
    ParameterSpec,
    PoseNoiseSpec,
    ProtocolError,
    TrialError,
    TrialRequest,
    TrialResult,
    decode_reply,
    decode_request,
    encode,
)
from graspbo_common.space import Parameter, ParameterError, ParameterSpace

CURRENT = b'"version":%d' % PROTOCOL_VERSION


def request() -> TrialRequest:
    return TrialRequest(
        run_id="r1",
        trial=3,
        attempt=1,
        objective=ObjectiveSpec("grasp", object="mug", noise=PoseNoiseSpec(0.002, 0.02, 0.01)),
        params={"distance_m": 0.02, "offset_m": -0.01},
        noise_seed=42,
    )


def test_request_round_trips_through_json() -> None:
    payload = encode(request())
    assert payload.startswith(b'{"type":"trial_request"')
    assert decode_request(payload) == request()


def test_result_and_error_round_trip_and_are_told_apart() -> None:
    result = TrialResult(
        run_id="r1",
        trial=3,
        attempt=1,
        worker_id="w0",
        value=0.12,
        seconds=0.002,
        grasp=GraspData(contact_points=[[0.0, 0.1, 0.0]]),
    )
    error = TrialError(run_id="r1", trial=3, attempt=1, worker_id="w0", error="boom")
    assert decode_reply(encode(result)) == result
    assert decode_reply(encode(error)) == error


def test_numpy_values_encode_as_plain_numbers() -> None:
    result = TrialResult(
        run_id="r",
        trial=0,
        attempt=0,
        worker_id="w",
        value=np.float64(0.5),
        seconds=1.0,
        diagnostics={"epsilon": np.float32(0.25), "normal": np.array([0.0, 1.0])},
    )
    assert decode_reply(encode(result)).diagnostics == {"epsilon": 0.25, "normal": [0.0, 1.0]}


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        (b"", "not a trial request"),
        (b"\xff\x00garbage", "not a trial request"),
        (b'{"type":"trial_result"}', "not a trial request"),
        (encode(request()).replace(b'"trial":3', b'"trial":"3"'), "Expected `int`"),
        (
            encode(request()).replace(CURRENT, b'"version":%d' % (PROTOCOL_VERSION + 1)),
            f"version {PROTOCOL_VERSION + 1} is not supported",
        ),
        (encode(request()).replace(b'"noise_seed"', b'"evil":1,"noise_seed"'), "unknown field"),
    ],
)
def test_malformed_requests_raise_protocol_errors(payload: bytes, message: str) -> None:
    with pytest.raises(ProtocolError, match=message):
        decode_request(payload)


def test_keys_are_versioned_and_ids_validated() -> None:
    assert keys.worker_trial("host-1.w0") == "graspbo/v1/worker/host-1.w0/trial"
    assert keys.worker_id_from_key("graspbo/v1/worker/w7/alive") == "w7"
    assert keys.worker_id_from_key("graspbo/v1/worker/w7/trial") is None
    with pytest.raises(ValueError, match="is not valid"):
        keys.worker_trial("a/b")
    with pytest.raises(ValueError, match="is not valid"):
        keys.run_event("*")


def test_an_asset_key_is_its_sha256() -> None:
    digest = "ab" * 32
    assert keys.asset(digest) == f"graspbo/v1/asset/{digest}"
    with pytest.raises(ValueError, match="is not a SHA-256"):
        keys.asset("AB" * 32)
    with pytest.raises(ValueError, match="is not a SHA-256"):
        keys.asset("*")


def test_a_space_travels_inline_and_round_trips() -> None:
    space = ParameterSpace.of([Parameter("a", -1.0, 1.0, "m"), Parameter("b", 0.0, 2.0)])
    spec = ObjectiveSpec("my_robot:quality", space=ObjectiveSpec.inline(space))
    payload = encode(TrialRequest(run_id="r", trial=0, attempt=0, objective=spec, params={}))
    assert b'"space":[{"name":"a","low":-1.0,"high":1.0},{"name":"b"' in payload
    decoded = decode_request(payload).objective
    assert decoded == spec
    assert decoded.parameter_space() is not None
    assert decoded.parameter_space().names == ("a", "b")
    assert ObjectiveSpec("branin").parameter_space() is None


def test_the_optimiser_cannot_build_a_space_that_workers_would_refuse() -> None:
    # msgspec checks its length constraints only when decoding: construction checks them too.
    many = tuple(ParameterSpec(f"p{i}", 0.0, 1.0) for i in range(MAX_SPACE_PARAMETERS + 1))
    with pytest.raises(ParameterError, match="space has 65 parameters: expected at most 64"):
        ObjectiveSpec("branin", space=many)
    with pytest.raises(ParameterError, match="has 65 characters: expected at most 64"):
        ParameterSpec("x" * 65, 0.0, 1.0)
    with pytest.raises(ParameterError, match="bounds must be finite"):
        ParameterSpec("x", 0.0, float("inf"))
    with pytest.raises(ParameterError, match="the grasp objective's space comes from"):
        ObjectiveSpec("grasp", space=(ParameterSpec("x", 0.0, 1.0),))


@pytest.mark.parametrize("seed", [b"-1", b"-9223372036854775809", b"1.5", b'"7"', b"true"])
def test_a_request_with_a_bad_noise_seed_is_malformed_naming_the_field(seed: bytes) -> None:
    # C6 of issue 30: -1 decoded, and NumPy refused it mid-evaluation ("expected non-negative
    # integer"), which the worker reported as a failed evaluation, not a bad request.
    payload = encode(request()).replace(b'"noise_seed":42', b'"noise_seed":' + seed)
    with pytest.raises(ProtocolError, match=r"at `\$\.noise_seed`") as error:
        decode_request(payload)
    assert "\n" not in str(error.value)
    assert decode_request(encode(request()).replace(b'"noise_seed":42', b'"noise_seed":0'))


def test_the_optimiser_cannot_build_a_request_with_a_negative_noise_seed() -> None:
    with pytest.raises(ValueError, match="noise_seed -1: expected an integer >= 0"):
        TrialRequest(run_id="r", trial=0, attempt=0, objective=ObjectiveSpec("branin"),
                     params={}, noise_seed=-1)  # fmt: skip
