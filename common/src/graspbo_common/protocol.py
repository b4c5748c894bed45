"""The wire protocol: typed, versioned messages between the optimiser and the workers.

Messages are JSON (readable with any Zenoh tool, writable from any language a robot speaks),
encoded and validated by msgspec. Every message carries ``version``; a receiver rejects a
version it does not know. A payload that does not decode raises :class:`ProtocolError`; the
services log it with its key and drop it.

A trial request names an objective, not code: ``grasp`` (the PyBullet simulator, or a real
robot behind the same worker interface), a synthetic benchmark, or ``package.module:function``.
A request is data, never a reference to the worker's files: a user's parameter space travels
inline (:class:`ParameterSpec`, at most :data:`MAX_SPACE_PARAMETERS` parameters with names of
at most :data:`MAX_PARAMETER_NAME` characters), read from its TOML file by the optimiser on
its own host.

Version 2 carries the space inline; version 1 named a file on the worker's host
(``objective.space_file``), which any client could point at ``/dev/zero`` or a secret.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import msgspec

from graspbo_common.errors import GraspboError
from graspbo_common.space import Parameter, ParameterError, ParameterSpace

__all__ = [
    "MAX_PARAMETER_NAME",
    "MAX_SPACE_PARAMETERS",
    "PROTOCOL_VERSION",
    "GraspData",
    "ObjectiveSpec",
    "ParameterSpec",
    "PoseNoiseSpec",
    "ProtocolError",
    "TrialError",
    "TrialEvent",
    "TrialEventKind",
    "TrialRequest",
    "TrialResult",
    "WorkerInfo",
    "decode_reply",
    "decode_request",
    "decode_worker_info",
    "encode",
    "non_finite_field",
]

PROTOCOL_VERSION = 2
# Ten times the largest space graspbo runs (6 grasp parameters, Hartmann-6), and small enough
# that a request stays a few kilobytes however it is filled.
MAX_SPACE_PARAMETERS = 64
MAX_PARAMETER_NAME = 64


class ProtocolError(GraspboError, ValueError):
    """A payload that is not a valid graspbo message."""


class PoseNoiseSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Gaussian noise on the executed hand pose and on the measured quality."""

    position_sigma_m: float = 0.0
    rotation_sigma_rad: float = 0.0
    output_sigma: float = 0.0


class ParameterSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True, omit_defaults=True):
    """One parameter of a space a request carries: ``low <= value <= high``, ``name`` an
    identifier, both bounds finite (checked as :class:`~graspbo_common.space.Parameter`
    checks them, also when a payload is decoded). ``type`` and ``log`` are sent only when
    they are not the defaults (a float on a linear scale), so such a space's requests read
    as they did before integers."""

    name: Annotated[str, msgspec.Meta(min_length=1, max_length=MAX_PARAMETER_NAME)]
    low: float
    high: float
    kind: str = msgspec.field(default="float", name="type")
    log: bool = False

    def __post_init__(self) -> None:
        # Raised while decoding, a ValueError is the payload's validation error, with its path.
        # The length is checked here too: msgspec checks its constraints only when decoding,
        # and the optimiser must not build a request that every worker would refuse.
        if len(self.name) > MAX_PARAMETER_NAME:
            raise ParameterError(
                f"parameter name {self.name[:16]!r}... has {len(self.name)} characters: "
                f"expected at most {MAX_PARAMETER_NAME}"
            )
        Parameter(self.name, self.low, self.high, kind=self.kind, log=self.log)


_InlineSpace = Annotated[
    tuple[ParameterSpec, ...], msgspec.Meta(min_length=1, max_length=MAX_SPACE_PARAMETERS)
]


class ObjectiveSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """What to evaluate: ``name`` is ``grasp``, a synthetic name or ``package.module:function``.

    ``object``, ``object_sha256``, ``hand``, ``noise``, ``closure`` and ``procedure`` apply
    to the grasp objective (the choices are in :mod:`graspbo_common.grasping` and
    :mod:`graspbo_common.hands`); ``space`` to a synthetic or user function, in place of the
    space it comes with (``--space FILE.toml``, read by the optimiser). With
    ``object_sha256`` the object is a user's mesh, not a catalogue name: the worker fetches
    its bytes from :func:`graspbo_common.keys.asset` and checks them against the hash
    (``object`` is then only its display name).
    """

    name: str
    object: str | None = None
    object_sha256: str | None = None
    hand: str = "barrett"
    noise: PoseNoiseSpec | None = None
    space: _InlineSpace | None = None
    closure: str = "rigid"
    procedure: str = "place"
    touch_m: float = 3e-4
    # A message without these predates the dynamic closing: it meant the kinematic grasper.
    physics: str = "kinematic"
    lift_test: bool = False
    score: str = "quality"
    object_mass_kg: float | None = None

    def __post_init__(self) -> None:
        if self.space is None:
            return
        if self.name == "grasp":
            raise ParameterError(
                "space: the grasp objective's space comes from its object and hand: "
                "expected no space"
            )
        if len(self.space) > MAX_SPACE_PARAMETERS:
            raise ParameterError(
                f"space has {len(self.space)} parameters: expected at most {MAX_SPACE_PARAMETERS}"
            )
        self.parameter_space()  # duplicate names

    def parameter_space(self) -> ParameterSpace | None:
        """The space the request carries, or None for the objective's own."""
        if self.space is None:
            return None
        return ParameterSpace(
            tuple(Parameter(p.name, p.low, p.high, kind=p.kind, log=p.log) for p in self.space)
        )

    @staticmethod
    def inline(space: ParameterSpace) -> tuple[ParameterSpec, ...]:
        """``space`` as a request carries it (names and bounds; units stay with the run)."""
        return tuple(
            ParameterSpec(p.name, p.low, p.high, kind=p.kind, log=p.log) for p in space.parameters
        )


MAX_EXECUTIONS = 1024


class TrialRequest(msgspec.Struct, frozen=True, tag="trial_request", forbid_unknown_fields=True):
    run_id: str
    trial: int
    attempt: int
    objective: ObjectiveSpec
    params: dict[str, float]
    # Checked as the payload decodes: NumPy refuses a negative seed only mid-evaluation, which
    # would pass a bad request off as a failed evaluation.
    noise_seed: Annotated[int, msgspec.Meta(ge=0)] | None = None
    version: int = PROTOCOL_VERSION
    # > 0: not a trial but the run's report of its chosen grasp: execute it this many times
    # (at most MAX_EXECUTIONS) under the objective's pose noise (the grasp objective only)
    # and reply its robustness.
    executions: int = 0

    def __post_init__(self) -> None:
        # msgspec checks Meta constraints only when decoding: the optimiser must not build a
        # request that every worker would refuse.
        if self.noise_seed is not None and self.noise_seed < 0:
            raise ProtocolError(f"noise_seed {self.noise_seed}: expected an integer >= 0")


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
    # False: the objective met its value but broke the user's constraint (objective_outcome).
    feasible: bool = True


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


MAX_SERVED = 1024


class WorkerInfo(msgspec.Struct, frozen=True, tag="worker_info", forbid_unknown_fields=True):
    """What a worker answers on ``graspbo/v1/worker/<id>/serves``: the objectives it
    evaluates (``grasp``, the synthetic ones, each ``--allow`` entry), so that an optimiser
    can tell before its first trial whether any live worker serves its objective."""

    worker_id: str
    serves: tuple[str, ...]
    evaluator: str = "graspbo_worker.evaluator:TrialEvaluator"
    version: int = PROTOCOL_VERSION

    def __post_init__(self) -> None:
        if len(self.serves) > MAX_SERVED:
            raise msgspec.ValidationError(f"a worker serves at most {MAX_SERVED} objectives")


def _enc_hook(obj: Any) -> Any:
    # NumPy scalars and arrays reach the protocol from the simulator and user objectives.
    if hasattr(obj, "tolist"):
        return obj.tolist()
    raise NotImplementedError(f"cannot encode {type(obj).__name__} in a graspbo message")


_encoder = msgspec.json.Encoder(enc_hook=_enc_hook)
_request_decoder = msgspec.json.Decoder(TrialRequest)
_reply_decoder = msgspec.json.Decoder(TrialResult | TrialError)
_info_decoder = msgspec.json.Decoder(WorkerInfo)


def encode(message: msgspec.Struct) -> bytes:
    return _encoder.encode(message)


def non_finite_field(value: Any, path: str) -> str | None:
    """The first field under ``value`` (named from ``path``) that holds NaN or an infinity,
    as ``path.key[3]=nan``; None if every number in it is finite. JSON has no NaN: encoded,
    such a field would be ``null``, and a reply with it malformed."""
    builtins = msgspec.to_builtins(value, enc_hook=_enc_hook)
    stack: list[tuple[str, Any]] = [(path, builtins)]
    while stack:
        where, item = stack.pop()
        if isinstance(item, float) and not math.isfinite(item):
            return f"{where}={item}"
        if isinstance(item, dict):
            stack.extend((f"{where}.{k}", v) for k, v in reversed(item.items()))
        elif isinstance(item, list):
            stack.extend((f"{where}[{i}]", v) for i, v in reversed(list(enumerate(item))))
    return None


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


def decode_worker_info(payload: bytes) -> WorkerInfo:
    try:
        return _check_version(_info_decoder.decode(payload))
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise ProtocolError(f"not a worker's info: {exc}") from None


def decode_reply(payload: bytes) -> TrialResult | TrialError:
    try:
        return _check_version(_reply_decoder.decode(payload))
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise ProtocolError(f"not a trial result or error: {exc}") from None
