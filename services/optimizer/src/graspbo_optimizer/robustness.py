"""The run's report of its chosen grasp: does it survive being executed?

A grasp found by trials is one execution of a commanded pose; the robot that uses it
executes it with pose error. Once a grasp run stops, one worker executes the reported grasp
``N`` times (:attr:`RunSettings.report_executions`, 32 by default) under the run's own pose
noise, or, for a run without one, the pose noise of the unscented-BO paper (Nogueira et
al. 2016: 2 mm and 0.02 rad per axis), and replies the quality's mean, 10th percentile and
force-closure share (and, with the lift-and-shake test, the held share). The grasp is
**fragile** when its mean is below half its noise-free quality or it reaches force
closure in under 80 % of the executions.

The request is an ordinary trial request of the run (its trial number one past the last
trial) with ``executions`` set: the worker answers it with its robust quality, not a
trial's value, and nothing of it enters the model or the trials.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from typing import Any

import msgspec
import zenoh
from graspbo_common import keys
from graspbo_common.protocol import (
    PoseNoiseSpec,
    ProtocolError,
    TrialError,
    TrialRequest,
    decode_reply,
    encode,
)
from graspbo_common.zenoh_config import unanswered

__all__ = ["DEFAULT_EXECUTIONS", "REPORT_NOISE", "fragile", "report_robustness"]

log = logging.getLogger("graspbo.optimizer")

DEFAULT_EXECUTIONS = 32
REPORT_NOISE = PoseNoiseSpec(position_sigma_m=0.002, rotation_sigma_rad=0.02)
FRAGILE_MEAN_SHARE = 0.5
FRAGILE_CLOSURE_SHARE = 0.8


def fragile(robust: dict[str, Any]) -> bool:
    """Whether a robust quality says the grasp will often fail when executed."""
    noise_free = float(robust["noise_free"])
    low_mean = noise_free > 0 and float(robust["mean"]) < FRAGILE_MEAN_SHARE * noise_free
    return low_mean or float(robust["force_closure_share"]) < FRAGILE_CLOSURE_SHARE


def report_noise(objective: Any) -> PoseNoiseSpec:
    """The run's pose noise (no output noise: the report measures the executed grasp), or
    :data:`REPORT_NOISE` for a run without pose noise."""
    noise = objective.noise
    if noise is None or (noise.position_sigma_m == 0 and noise.rotation_sigma_rad == 0):
        return REPORT_NOISE
    return PoseNoiseSpec(noise.position_sigma_m, noise.rotation_sigma_rad, 0.0)


def report_robustness(
    session: zenoh.Session,
    workers: Sequence[str],
    settings: Any,
    params: dict[str, float],
    trial: int,
) -> dict[str, Any]:
    """The chosen grasp's robustness from the first of ``workers`` that answers: the robust
    quality with its noise and verdict, or ``{"error": why}``."""
    objective = msgspec.structs.replace(settings.objective, noise=report_noise(settings.objective))
    request = TrialRequest(
        run_id=settings.run_id,
        trial=trial,
        attempt=0,
        objective=objective,
        params=params,
        noise_seed=settings.seed,
        executions=settings.report_executions,
    )
    why = "no worker to execute it"
    for worker in workers:
        try:
            answer = _ask(session, worker, request, settings.trial_timeout_s)
        except (ProtocolError, zenoh.ZError) as exc:
            why = f"{worker}: {exc}"
            continue
        if isinstance(answer, str):
            why = answer
            continue
        robust = dict(answer.diagnostics.get("robust", {}))
        if not robust:
            why = f"{worker} answered without a robust quality"
            continue
        noise = objective.noise
        assert noise is not None
        robust["position_sigma_m"] = noise.position_sigma_m
        robust["rotation_sigma_rad"] = noise.rotation_sigma_rad
        robust["fragile"] = fragile(robust)
        robust["worker"] = worker
        return robust
    log.warning("the reported grasp's robustness is not known: %s", why)
    return {"error": why}


def _ask(session: zenoh.Session, worker: str, request: TrialRequest, timeout_s: float) -> Any:
    """The worker's TrialResult, or why there is none (a string)."""
    key = keys.worker_trial(worker)
    # A second past the trial timeout: the worker's own reply at its deadline may be late.
    wait_s = timeout_s + 1.0
    errors: list[str] = []
    started = time.monotonic()
    for reply in session.get(key, payload=encode(request), timeout=wait_s):
        if reply.ok is None:
            if reply.err is not None:
                errors.append(reply.err.payload.to_string())
            continue
        answer = decode_reply(reply.ok.payload.to_bytes())
        if isinstance(answer, TrialError):
            return f"{worker}: {answer.error}"
        if (answer.run_id, answer.trial) != (request.run_id, request.trial):
            return f"{worker} answered a different request"
        return answer
    return f"{worker}: {unanswered(key, wait_s, time.monotonic() - started, errors)}"
