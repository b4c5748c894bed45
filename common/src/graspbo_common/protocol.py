"""The wire protocol: typed, versioned messages between the optimiser and the workers.

Messages are JSON (readable with any Zenoh tool, writable from any language a robot speaks),
encoded and validated by msgspec. Every message carries ``version``; a receiver rejects a
version it does not know. A payload that does not decode raises :class:`ProtocolError`; the
services log it with its key and drop it.

A trial request names an objective, not code: ``grasp`` (the PyBullet simulator, or a real
robot behind the same worker interface), a synthetic benchmark, or ``package.module:function``.
"""

from __future__ import annotations

from typing import Any, Literal

import msgspec

from graspbo_common.errors import GraspboError

__all__ = [
    "PROTOCOL_VERSION",
    "GraspData",
    "ObjectiveSpec",
    "PoseNoiseSpec",
    "ProtocolError",
    "TrialError",
    "TrialEvent",
    "TrialEventKind",
    "TrialRequest",
    "TrialResult",
    "decode_reply",
    "decode_request",
    "encode",
]

PROTOCOL_VERSION = 1


class ProtocolError(GraspboError, ValueError):
    """A payload that is not a valid graspbo message."""


class PoseNoiseSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Gaussian noise on the executed hand pose and on the measured quality."""

    position_sigma_m: float = 0.0
    rotation_sigma_rad: float = 0.0
    output_sigma: float = 0.0


class ObjectiveSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """What to evaluate: ``name`` is ``grasp``, a synthetic name or ``package.module:function``.

    ``object``, ``object_sha256``, ``hand``, ``noise``, ``closure`` and ``procedure`` apply
    to the grasp objective (the choices are in :mod:`graspbo_common.grasping` and
    :mod:`graspbo_common.hands`); ``space_file`` to a user function. With ``object_sha256``
    the object is a user's mesh, not a catalogue name: the worker fetches its bytes from
    :func:`graspbo_common.keys.asset` and checks them against the hash (``object`` is then
    only its display name).
    """

    name: str
    object: str | None = None
    object_sha256: str | None = None
    hand: str = "barrett"
    noise: PoseNoiseSpec | None = None
    space_file: str | None = None
    closure: str = "rigid"
    procedure: str = "place"
    touch_m: float = 3e-4
    # A message without these predates the dynamic closing: it meant the kinematic grasper.
    physics: str = "kinematic"
    lift_test: bool = False
    score: str = "quality"
    object_mass_kg: float | None = None


MAX_EXECUTIONS = 1024


class TrialRequest(msgspec.Struct, frozen=True, tag="trial_request", forbid_unknown_fields=True):
    run_id: str
    trial: int
    attempt: int
    objective: ObjectiveSpec
    params: dict[str, float]
    noise_seed: int | None = None
    version: int = PROTOCOL_VERSION
    # > 0: not a trial but the run's report of its chosen grasp: execute it this many times
    # (at most MAX_EXECUTIONS) under the objective's pose noise (the grasp objective only)
    # and reply its robustness.
    executions: int = 0


class GraspData(msgspec.Struct, frozen=True):
    """What a viewer needs to draw a grasp (object frame, metres, quaternions xyzw)."""

    contact_points: list[list[float]] = []
    contact_normals: list[list[float]] = []
    contact_links: list[str] = []
    link_poses: dict[str, list[float]] = {}  # name -> [x, y, z, qx, qy, qz, qw]
    joint_angles: dict[str, float] = {}
    commanded_pose: list[float] = []
    executed_pose: list[float] = []
    mu: float = 0.5


class TrialResult(msgspec.Struct, frozen=True, tag="trial_result"):
    run_id: str
    trial: int
    attempt: int
    worker_id: str
    value: float
    seconds: float
    value_noise_free: float | None = None
    diagnostics: dict[str, Any] = {}
    grasp: GraspData | None = None
    version: int = PROTOCOL_VERSION


class TrialError(msgspec.Struct, frozen=True, tag="trial_error"):
    run_id: str
    trial: int
    attempt: int
    worker_id: str
    error: str
    kind: Literal["evaluation", "bad_request", "non_finite"] = "evaluation"
    version: int = PROTOCOL_VERSION


TrialEventKind = Literal["issued", "completed", "failed", "reissued"]


class TrialEvent(msgspec.Struct, frozen=True, tag="trial_event"):
    """A trial state change as the optimiser journals and publishes it."""

    run_id: str
    event: TrialEventKind
    trial: int
    attempt: int
    worker_id: str | None = None
    value: float | None = None
    reason: str | None = None
    version: int = PROTOCOL_VERSION


def _enc_hook(obj: Any) -> Any:
    # NumPy scalars and arrays reach the protocol from the simulator and user objectives.
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise NotImplementedError(f"cannot encode {type(obj).__name__} in a graspbo message")


_encoder = msgspec.json.Encoder(enc_hook=_enc_hook)
_request_decoder = msgspec.json.Decoder(TrialRequest)
_reply_decoder = msgspec.json.Decoder(TrialResult | TrialError)


def encode(message: msgspec.Struct) -> bytes:
    return _encoder.encode(message)


def _check_version(message: Any) -> Any:
    if message.version != PROTOCOL_VERSION:
        raise ProtocolError(
            f"protocol version {message.version} is not supported: expected {PROTOCOL_VERSION}"
        )
    return message


def decode_request(payload: bytes) -> TrialRequest:
    try:
        return _check_version(_request_decoder.decode(payload))
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise ProtocolError(f"not a trial request: {exc}") from None


def decode_reply(payload: bytes) -> TrialResult | TrialError:
    try:
        return _check_version(_reply_decoder.decode(payload))
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise ProtocolError(f"not a trial result or error: {exc}") from None
