"""Ask/tell Bayesian optimisation of grasp quality: the paper's loop (Fig. 2) as an object.

``ask()`` proposes the next trial, ``tell(trial, value)`` reports its quality. Between them
the optimiser keeps every trial's state (pending, complete, failed), so several workers can
run trials at once::

    opt = Optimizer(space, strategy="bo", seed=0)
    while opt.stop_reason(max_trials=60) is None:
        trial = opt.ask()
        opt.tell(trial.trial, objective(trial.params))

Strategy ``bo`` (the paper's): zero-mean GP with Matérn-3/2 kernel on standardised
observations, EI with margin xi, maximised by DIRECT; hyperparameters by MAP under BoTorch's
priors after a 5-point Sobol start (both measured better than the paper's bare ML-II after
one random point; selectable). Strategy ``random``: uniform trials.

Pending trials (asked, not yet told) are handled by the Kriging believer: the GP is
conditioned on its own posterior mean at each pending point, which leaves the mean unchanged
but collapses the variance there, so EI sends the next worker elsewhere. Failed trials (the
objective raised, or returned NaN or inf) are recorded and never shown to the GP; once there
are failed and complete trials, a GP classifier of feasibility learns from both and the
acquisition is EI x P(feasible) (:mod:`graspbo_optimizer.feasibility`; ``failure_model``
``"pessimistic"`` also has the acquisition's GP believe the worst observed value at the failed
points, ``"none"`` only avoids them). Proposals avoid the failed points and the pending ones.
An objective may also return ``{"value": v, "feasible": False}`` (a user's constraint broken:
a collision, a limit): the value goes to the GP, the point to the classifier as infeasible
(and, pessimistic, the acquisition believes the worst value there too); it is never the best.

Stop rule (``stop_rule``): ``paper`` stops once at least ``min_trials`` trials are complete
and the best EI it can find is below ``stop_ei`` times the GP's signal standard deviation
(both in standardised units). ``robust`` (the default) asks for more: EI below that on
``stop_patience`` consecutive asks, at least ``min_trials_per_dim`` x d trials, and a fit
that is not degenerate (:func:`graspbo_optimizer.hyperprior.degeneracy`). Either way the run
also ends when ``max_trials`` trials have been issued; ``stop_detail`` says why it stopped.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from graspbo_common.errors import GraspboError
from graspbo_common.objective_types import ObjectiveError, objective_value
from graspbo_common.space import ParameterSpace
from numpy.typing import NDArray

from graspbo_optimizer.blas import blas_threads
from graspbo_optimizer.direct import direct_minimize, scipy_direct_minimize
from graspbo_optimizer.expected_improvement import (
    XiMode,
    expected_improvement,
    exploration_margin,
    log_expected_improvement,
)
from graspbo_optimizer.feasibility import (
    FAILURE_MODELS,
    FailureModel,
    FeasibilityClassifier,
)
from graspbo_optimizer.gaussian_process import GaussianProcess, Hyperparameters
from graspbo_optimizer.hyperprior import (
    HYPERPRIORS,
    HyperpriorName,
    check_prior,
    degeneracy,
    hyperprior,
)
from graspbo_optimizer.initial_design import InitialDesign, initial_points
from graspbo_optimizer.marginal_likelihood import HyperparameterBounds, fit_hyperparameters
from graspbo_optimizer.unscented import (
    SigmaPoints,
    sigma_points,
    unscented_expected_improvement,
    unscented_log_expected_improvement,
    unscented_mean,
)

__all__ = ["BOConfig", "Optimizer", "OptimizerError", "Proposal", "Trial", "TrialRecord"]

Array = NDArray[np.float64]
log = logging.getLogger(__name__)
Strategy = Literal["bo", "ubo", "random"]
Direction = Literal["maximize", "minimize"]
TrialState = Literal["pending", "complete", "failed"]
StopReason = Literal["ei", "budget"]
IncumbentRule = Literal["observed", "posterior_mean", "unscented_mean"]
# Above this many parameters ARD's extra hyperparameters cost more than they tell within a
# few dozen trials (Hartmann-6, 40 trials: median regret 1.7 with ARD, 0.05 without).
ARD_MAX_DIM = 3


class OptimizerError(GraspboError, ValueError):
    """The optimiser was asked something that contradicts its state."""


# Observed values beyond this in magnitude are standardised by a rescaled path (their squares
# would overflow float64); below it the plain one, bit for bit as before.
HUGE_VALUE = 1e150


@dataclass(frozen=True)
class BOConfig:
    """Settings of the ``bo`` strategy. Defaults follow the paper unless measured otherwise
    (see docs and ``bench/``)."""

    # Measured defaults (docs/optimizer.md, bench/compare_configs.py); the paper's single
    # random x0, bare ML-II and its stop rule stay selectable.
    n_initial: int = 5
    initial_design: InitialDesign = "sobol"
    # One length scale per parameter (ARD) or the paper's single one; "auto": ARD up to
    # ARD_MAX_DIM parameters, where it measured better (docs/optimizer.md).
    ard: bool | Literal["auto"] = "auto"
    fit_hyperparameters: bool = True
    lengthscale: float = 0.25
    signal_variance: float = 1.0
    noise_variance: float = 1e-4
    refit_every: int = 5
    refit_until: int = 30
    n_restarts: int = 2
    restarts_until: int = 100
    bounds: HyperparameterBounds = field(default_factory=HyperparameterBounds)
    xi_mode: XiMode = "per_point"
    xi_fixed: float = 0.01
    direct: Literal["batch", "scipy"] = "batch"
    direct_maxfun_per_dim: int = 500
    stop_ei: float = 1e-4
    min_trials: int = 5
    stop_rule: Literal["paper", "robust"] = "robust"
    stop_patience: int = 3
    min_trials_per_dim: int = 5
    hyperprior: HyperpriorName = "botorch"
    # (median, sd of the log) replacing the named prior's term; None keeps it.
    lengthscale_prior: tuple[float, float] | None = None
    noise_prior: tuple[float, float] | None = None
    # Which complete trial incumbent() reports: the best observation, or the observed point
    # with the best GP posterior mean (a lucky noisy observation does not win it).
    incumbent: Literal["observed", "posterior_mean"] = "observed"
    # UBO (--strategy ubo): the input noise, one standard deviation per parameter in its
    # own units; kappa (None: 3 - d) and alpha of the unscented transform (unscented.py).
    input_noise: tuple[float, ...] | None = None
    ubo_kappa: float | None = None
    ubo_alpha: float = 0.0
    min_distance: float = 1e-3
    blas_threads: int | None = 1
    # Where trials fail: learnt by a GP classifier (EI x P(feasible)), or not ("none": the
    # failed points are only avoided); bench/failure_model.py measures the three.
    failure_model: FailureModel = "pessimistic"

    def __post_init__(self) -> None:
        if self.ard not in (True, False, "auto"):
            raise OptimizerError(f"ard must be true, false or 'auto', got {self.ard!r}")
        if self.n_initial < 1:
            raise OptimizerError(f"n_initial must be >= 1, got {self.n_initial}")
        if self.refit_every < 1:
            raise OptimizerError(f"refit_every must be >= 1, got {self.refit_every}")
        if self.xi_mode not in ("paper", "per_point", "fixed"):
            raise OptimizerError(
                f"unknown xi mode {self.xi_mode!r}: expected paper, per_point or fixed"
            )
        if self.initial_design not in ("random", "center", "sobol"):
            raise OptimizerError(
                f"unknown initial design {self.initial_design!r}: expected random, center or sobol"
            )
        if self.direct not in ("batch", "scipy"):
            raise OptimizerError(f"unknown DIRECT {self.direct!r}: expected batch or scipy")
        if self.stop_rule not in ("paper", "robust"):
            raise OptimizerError(f"unknown stop rule {self.stop_rule!r}: expected paper or robust")
        if self.stop_patience < 1:
            raise OptimizerError(
                f"stop_patience must be >= 1 (asks in a row with EI spent), got "
                f"{self.stop_patience}"
            )
        if self.min_trials_per_dim < 0:
            raise OptimizerError(f"min_trials_per_dim must be >= 0, got {self.min_trials_per_dim}")
        if self.incumbent not in ("observed", "posterior_mean"):
            raise OptimizerError(
                f"unknown incumbent {self.incumbent!r}: expected observed or posterior_mean"
            )
        if self.input_noise is not None and not all(
            math.isfinite(v) and v >= 0 for v in self.input_noise
        ):
            raise OptimizerError(
                f"input noise {self.input_noise!r}: expected finite standard deviations >= 0"
            )
        if not (math.isfinite(self.ubo_alpha) and 0.0 <= self.ubo_alpha <= 1.0):
            raise OptimizerError(f"ubo_alpha must be in [0, 1], got {self.ubo_alpha}")
        if self.failure_model not in FAILURE_MODELS:
            raise OptimizerError(
                f"unknown failure model {self.failure_model!r}: expected one of "
                f"{', '.join(FAILURE_MODELS)}"
            )
        if self.hyperprior not in HYPERPRIORS:
            raise OptimizerError(
                f"unknown hyperprior {self.hyperprior!r}: expected one of {', '.join(HYPERPRIORS)}"
            )
        for label, term in (("length-scale", self.lengthscale_prior), ("noise", self.noise_prior)):
            if term is not None:
                try:
                    check_prior(label, term)
                except ValueError as exc:
                    raise OptimizerError(str(exc)) from None

    def uses_ard(self, dim: int) -> bool:
        """Whether a ``dim``-parameter space gets one length scale per parameter."""
        return dim <= ARD_MAX_DIM if self.ard == "auto" else bool(self.ard)


@dataclass(frozen=True)
class Trial:
    """What ``ask()`` hands out: a trial number and the parameters to try."""

    trial: int
    params: dict[str, float]
    unit: Array = field(repr=False)


@dataclass(frozen=True)
class Proposal:
    """One acquisition step: the chosen point and what the model said about it."""

    unit: Array
    max_ei: float
    xi: float
    seconds: float
    hyperparameters: dict[str, Any] | None
    source: Literal["initial", "ei", "random"]
    # P(feasible) at the point when the failure model was used (max_ei then includes it).
    p_feasible: float | None = None


@dataclass
class TrialRecord:
    trial: int
    params: dict[str, float]
    unit: Array = field(repr=False)
    state: TrialState = "pending"
    value: float | None = None
    error: str | None = None
    ask_seconds: float = 0.0
    proposal: Proposal | None = field(default=None, repr=False)
    # A complete trial that broke the user's constraint: in the GP, never the best.
    feasible: bool = True

    def as_best(self) -> dict[str, Any]:
        """The ``best`` entry of run outputs: ``{params, value, trial}``."""
        return {"params": self.params, "value": self.value, "trial": self.trial}

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "trial": self.trial,
            "params": self.params,
            "state": self.state,
            "value": self.value,
            "ask_seconds": self.ask_seconds,
        }
        if self.error is not None:
            out["error"] = self.error
        if not self.feasible:
            out["feasible"] = False
        if self.proposal is not None and self.proposal.source == "ei":
            out["max_ei"] = self.proposal.max_ei
            out["xi"] = self.proposal.xi
            if self.proposal.p_feasible is not None:
                out["p_feasible"] = self.proposal.p_feasible
        return out


class Optimizer:
    """Bayesian (or random) optimisation of a black-box quality over a parameter space."""

    def __init__(
        self,
        space: ParameterSpace,
        strategy: Strategy = "bo",
        seed: int | None = None,
        config: BOConfig | None = None,
        direction: Direction = "maximize",
    ) -> None:
        if strategy not in ("bo", "ubo", "random"):
            raise OptimizerError(f"unknown strategy {strategy!r}: expected bo, ubo or random")
        if direction not in ("maximize", "minimize"):
            raise OptimizerError(f"unknown direction {direction!r}: expected maximize or minimize")
        self.direction: Direction = direction
        # The model maximises; a minimised objective reaches it negated (values are kept and
        # reported as told).
        self._sign = 1.0 if direction == "maximize" else -1.0
        self.space = space
        self.strategy: Strategy = strategy
        self.config = config or BOConfig()
        self._sigma = self._unscented_points() if strategy == "ubo" else None
        self.seed = seed
        design_seq, fit_seq = np.random.SeedSequence(seed).spawn(2)
        self._rng = np.random.default_rng(design_seq)
        self._fit_rng = np.random.default_rng(fit_seq)
        self._initial = initial_points(
            self.config.initial_design, self.config.n_initial, space.dim, self._rng
        )
        self._records: dict[int, TrialRecord] = {}
        self._next_id = 0
        # Observations in the order they were told: the GP's rows.
        self._X: list[Array] = []
        self._y: list[float] = []
        self._told: list[TrialRecord] = []  # the records of the GP's rows
        q = space.dim if self.config.uses_ard(space.dim) else 1
        self.hyperparameters = Hyperparameters(
            lengthscales=np.full(q, self.config.lengthscale),
            signal_variance=self.config.signal_variance,
            noise_variance=self.config.noise_variance,
        )
        self._fitted_at = 0
        self._gp: GaussianProcess | None = None
        self._proposal: Proposal | None = None
        self._best: TrialRecord | None = None
        self.refit_seconds: list[float] = []
        self._prior = hyperprior(
            self.config.hyperprior,
            space.dim,
            self.config.lengthscale_prior,
            self.config.noise_prior,
        )
        self.degenerate_fits = 0  # fits that landed on a bound or explained all as noise
        self.degenerate: str | None = None  # why the current fit is degenerate
        self._spent_asks = 0  # consecutive proposals with EI below the stop threshold
        self._counted: Proposal | None = None
        self.stop_detail: str | None = None
        self._feasibility: FeasibilityClassifier | None = None
        self._feasibility_at = 0  # trials (complete + failed) the classifier was fitted on
        self._feasibility_grid_at = 0  # ... and the last time its grid was searched
        self._feasibility_said = ""

    # ----------------------------------------------------------------- state
    @property
    def trials(self) -> list[TrialRecord]:
        # Trial ids are handed out in insertion order, so the dict is in trial order.
        return list(self._records.values())

    def record(self, trial: int) -> TrialRecord:
        """The record of one trial."""
        record = self._records.get(trial)
        if record is None:
            raise OptimizerError(f"unknown trial {trial}: it was never asked")
        return record

    @property
    def n_complete(self) -> int:
        return len(self._y)

    @property
    def pending(self) -> list[TrialRecord]:
        return [r for r in self.trials if r.state == "pending"]

    @property
    def best(self) -> TrialRecord | None:
        """The feasible complete trial with the best observed value (the highest, or the
        lowest when minimising; the first one on ties)."""
        return self._best

    def incumbent(self, rule: IncumbentRule | None = None) -> TrialRecord | None:
        """The trial to report as the best grasp, by ``rule`` (default ``config.incumbent``):
        the best observation, or the complete trial with the highest posterior mean of the GP
        with the current hyperparameters (side-effect free: it neither refits nor keeps the
        model)."""
        rule = rule or self.incumbent_rule
        if rule == "observed" or self.strategy == "random" or self.n_complete < 2:
            return self._best
        F, _, _ = self.standardised()
        X = np.asarray(self._X)
        with blas_threads(self.config.blas_threads):
            gp = GaussianProcess.fit(X, F, self.hyperparameters)
            if rule == "unscented_mean":
                if self._sigma is None:
                    raise OptimizerError("the unscented mean needs --strategy ubo")
                mean = unscented_mean(gp.posterior, X, self._sigma)
            else:
                mean, _ = gp.posterior(X)
        feasible = [i for i, r in enumerate(self._told) if r.feasible]
        if not feasible:
            return None
        best = max(feasible, key=lambda i: (float(mean[i]), -i))
        return self._told[best]

    @property
    def sigma_points(self) -> SigmaPoints | None:
        """A UBO run's sigma points of the input noise (unit cube); None for bo and random."""
        return self._sigma

    @property
    def incumbent_rule(self) -> IncumbentRule:
        """How this optimiser picks the grasp it reports."""
        # UBO reports the sample with the best unscented mean (Nogueira et al. 2016).
        if self.strategy == "ubo":
            return "unscented_mean"
        return self.config.incumbent if self.strategy == "bo" else "observed"

    def _unscented_points(self) -> SigmaPoints:
        noise = self.config.input_noise
        if noise is None:
            raise OptimizerError(
                "--strategy ubo needs the input noise: --input-noise SD,... (one per "
                "parameter) or, for a grasp run, the run's pose noise (--noise-position-m)"
            )
        if len(noise) != self.space.dim:
            raise OptimizerError(
                f"input noise has {len(noise)} values, expected {self.space.dim} "
                f"({', '.join(self.space.names)})"
            )
        sd_unit = np.asarray(noise, dtype=float) / (self.space.highs - self.space.lows)
        if np.any(sd_unit > 1.0):
            k = int(np.argmax(sd_unit))
            raise OptimizerError(
                f"input noise {noise[k]:g} on {self.space.names[k]} is wider than its whole range "
                f"({self.space.highs[k] - self.space.lows[k]:g}): a grasp that uncertain is "
                "anywhere in the box"
            )
        try:
            return sigma_points(np.diag(sd_unit**2), self.config.ubo_kappa)
        except ValueError as exc:
            raise OptimizerError(str(exc)) from None

    def reported(self) -> dict[str, Any] | None:
        """The ``incumbent`` entry of run outputs: the reported trial's ``{params, value,
        trial}`` and the ``rule`` that picked it."""
        chosen = self.incumbent()
        if chosen is None:
            return None
        return {**chosen.as_best(), "rule": self.incumbent_rule}

    # ------------------------------------------------------------ on disk
    def save(self, path: str | Path) -> Path:
        """Write the study (every trial and the settings) to ``path``:
        :mod:`graspbo_optimizer.study`."""
        from graspbo_optimizer.study import save_study

        return save_study(self, path)

    @classmethod
    def load(cls, path: str | Path) -> Optimizer:
        """The optimiser a :meth:`save` wrote, its trials told again."""
        from graspbo_optimizer.study import load_study

        return load_study(path)

    def to_csv(self, path: str | Path | None = None) -> str:
        """The trials as CSV text (also written to ``path`` if given); no pandas needed."""
        from graspbo_optimizer.study import write_csv

        return write_csv(self, path)

    def trials_dataframe(self) -> Any:
        """The trials as a pandas DataFrame (needs pandas)."""
        from graspbo_optimizer.study import trials_dataframe

        return trials_dataframe(self)

    # --------------------------------------------------------------- ask/tell
    def ask(self) -> Trial:
        """The next trial to run; accounts for every pending trial."""
        started = time.perf_counter()
        proposal = self._proposal or self._propose()
        self._proposal = None
        trial_id = self._next_id
        self._next_id += 1
        unit = np.clip(proposal.unit, 0.0, 1.0)
        params = self.space.from_unit(unit)
        if not self.space.plain:
            # The model sees the point the objective gets: an integer at its cell.
            unit = self.space.to_unit(params)
        ask_seconds = proposal.seconds + (time.perf_counter() - started)
        self._records[trial_id] = TrialRecord(
            trial=trial_id, params=params, unit=unit, ask_seconds=ask_seconds, proposal=proposal
        )
        return Trial(trial=trial_id, params=params, unit=unit)

    def tell(self, trial: int, value: float, feasible: bool = True) -> TrialRecord:
        """Report the quality of a trial; NaN or inf marks the trial failed. ``feasible``
        False: the point broke the user's constraint (the GP learns the value, the failure
        model the constraint; it is never the best)."""
        record = self._pending_record(trial)
        try:
            value = objective_value(value)
        except ObjectiveError as exc:
            return self.tell_failed(trial, str(exc))
        record.state = "complete"
        record.value = value
        record.feasible = bool(feasible)
        best, score = self._best, self._sign * value
        if record.feasible and (
            best is None or (score, -trial) > (self._sign * (best.value or 0.0), -best.trial)
        ):
            self._best = record
        self._X.append(record.unit)
        self._y.append(score)
        self._told.append(record)
        self._proposal = None
        return record

    def tell_failed(self, trial: int, error: str) -> TrialRecord:
        """Record that a trial could not be evaluated; it never reaches the GP."""
        record = self._pending_record(trial)
        record.state = "failed"
        record.error = error
        self._proposal = None
        return record

    def add_trial(
        self,
        params: dict[str, float],
        value: float | None = None,
        error: str | None = None,
        feasible: bool = True,
    ) -> TrialRecord:
        """Insert a trial that was run elsewhere (resuming a journal, warm-starting)."""
        unit = self.space.to_unit(params)
        trial_id = self._next_id
        self._next_id += 1
        self._records[trial_id] = TrialRecord(
            trial=trial_id, params=self.space.from_unit(unit), unit=unit
        )
        if error is not None:
            return self.tell_failed(trial_id, error)
        if value is not None:
            return self.tell(trial_id, value, feasible)
        self._proposal = None
        return self._records[trial_id]

    def _pending_record(self, trial: int) -> TrialRecord:
        record = self.record(trial)
        if record.state != "pending":
            raise OptimizerError(f"trial {trial} is already {record.state}; tell it only once")
        return record

    # ------------------------------------------------------------------ stop
    def stop_reason(self, max_trials: int | None = None) -> StopReason | None:
        """``'budget'`` once ``max_trials`` trials were issued; ``'ei'`` when EI is spent
        (by ``config.stop_rule``); ``stop_detail`` then says why."""
        if max_trials is not None and len(self._records) >= max_trials:
            self.stop_detail = f"{max_trials} trials issued"
            return "budget"
        cfg = self.config
        minimum = max(cfg.min_trials, 2)
        if self.strategy == "random" or self.n_complete < minimum:
            return None
        if cfg.stop_rule == "robust":
            minimum = max(minimum, cfg.min_trials_per_dim * self.space.dim)
        if self._proposal is None:
            self._proposal = self._propose()
        proposal = self._proposal
        if proposal.source != "ei":
            return None
        threshold = cfg.stop_ei * math.sqrt(self.hyperparameters.signal_variance)
        spent = proposal.max_ei < threshold
        if proposal is not self._counted:  # one count per proposal, however often asked
            self._counted = proposal
            self._spent_asks = self._spent_asks + 1 if spent else 0
        if not spent:
            return None
        detail = f"max EI {proposal.max_ei:.3g} < {cfg.stop_ei:g} sigma_f"
        if cfg.stop_rule == "paper":
            self.stop_detail = f"{detail} (the paper's rule)"
            return "ei"
        if self.n_complete < minimum or self._spent_asks < cfg.stop_patience:
            return None
        if self.degenerate is not None:
            return None  # a collapsed model's EI says nothing
        self.stop_detail = (
            f"{detail} on {self._spent_asks} asks in a row after {self.n_complete} trials "
            "(robust rule, fit not degenerate)"
        )
        return "ei"

    # ----------------------------------------------------------------- model
    def _propose(self) -> Proposal:
        # The matrices are small (n <= a few thousand): one BLAS thread is several times
        # faster than two fighting over a shared 2-core machine with the workers.
        with blas_threads(self.config.blas_threads):
            return self._propose_unlimited()

    def _propose_unlimited(self) -> Proposal:
        started = time.perf_counter()
        early = self._model_free_proposal(started)
        if early is not None:
            return early
        gp = self.model()
        xi = exploration_margin(
            self.config.xi_mode, gp.quadratic_form(), gp.n, self.config.xi_fixed
        )
        feasible_rows = [r.feasible for r in self._told]
        # EI improves on the best feasible value (on the best of all before any is feasible:
        # the failure model then has nothing feasible to contrast either).
        f_max = float(gp.F[feasible_rows].max() if any(feasible_rows) else gp.F.max())
        pending = [r.unit for r in self.trials if r.state == "pending"]
        failed = [r.unit for r in self.trials if r.state == "failed"]
        infeasible = [r.unit for r in self._told if not r.feasible]
        believer, feasibility = self._acquisition_model(gp, pending, failed + infeasible)
        sigma, alpha = self._sigma, self.config.ubo_alpha

        def log_ei(U: Array) -> Array:
            if sigma is not None:
                return unscented_log_expected_improvement(
                    believer.posterior, U, f_max, xi, sigma, alpha
                )
            mean, var = believer.posterior(U)
            return log_expected_improvement(mean, var, f_max, xi)

        def negative_log_acquisition(U: Array) -> Array:
            value = log_ei(U)
            if feasibility is not None:
                value = value + feasibility.log_probability(U)
            return -value

        minimise = direct_minimize if self.config.direct == "batch" else scipy_direct_minimize
        result = minimise(
            negative_log_acquisition,
            self.space.dim,
            maxfun=self.config.direct_maxfun_per_dim * self.space.dim,
        )
        unit = self._choose(result.X, result.f, pending + failed)
        max_ei = self._ei_at(unit, believer, f_max, xi)
        p_feasible = None
        if feasibility is not None:
            p_feasible = float(feasibility.probability(unit.reshape(1, -1))[0])
            max_ei *= p_feasible
        return Proposal(
            unit=unit,
            max_ei=max_ei,
            xi=xi,
            seconds=time.perf_counter() - started,
            hyperparameters=self.hyperparameters.to_dict(),
            source="ei",
            p_feasible=p_feasible,
        )

    def _model_free_proposal(self, started: float) -> Proposal | None:
        """A random-strategy trial, or one of the initial design (or uniform while nothing
        has completed); None once the model proposes."""
        issued = len(self._records)
        if self.strategy == "random":
            unit = self._rng.uniform(0.0, 1.0, self.space.dim)
            return Proposal(unit, math.nan, math.nan, time.perf_counter() - started, None, "random")
        if issued < len(self._initial) or self.n_complete == 0:
            unit = (
                self._initial[issued]
                if issued < len(self._initial)
                else self._rng.uniform(0.0, 1.0, self.space.dim)
            )
            return Proposal(
                unit, math.nan, math.nan, time.perf_counter() - started, None, "initial"
            )
        return None

    def _ei_at(self, unit: Array, believer: GaussianProcess, f_max: float, xi: float) -> float:
        """EI (UBO: unscented EI) at one point."""
        U = unit.reshape(1, -1)
        if self._sigma is not None:
            return float(
                unscented_expected_improvement(
                    believer.posterior, U, f_max, xi, self._sigma, self.config.ubo_alpha
                )[0]
            )
        mean, var = believer.posterior(U)
        return float(expected_improvement(mean, var, f_max, xi)[0])

    def _acquisition_model(
        self, gp: GaussianProcess, pending: list[Array], failed: list[Array]
    ) -> tuple[GaussianProcess, FeasibilityClassifier | None]:
        """The GP the acquisition reads (the Kriging believer at the pending points; with the
        pessimistic failure model, the worst value at the ``failed`` ones) and the feasibility
        classifier, if there is one."""
        believer = gp
        for x in pending:
            mean, _ = believer.posterior(x.reshape(1, -1))
            believer = believer.with_observation(x, float(mean[0]))
        feasibility = self.feasibility()
        if feasibility is not None and self.config.failure_model == "pessimistic":
            # Nothing will ever be learnt of f at a failed point, and an infeasible one is no
            # answer whatever its value: the acquisition's model believes the worst observed
            # value there, so that neither the variance nor the mean draws the next trial to
            # it (measured: bench/failure_model.py; the classifier alone is too soft to stop
            # EI from probing past a sharp boundary).
            worst = float(gp.F.min())
            for x in failed:
                believer = believer.with_observation(x, worst)
        return believer, feasibility

    def feasibility(self) -> FeasibilityClassifier | None:
        """The classifier of where trials fail, on every complete and failed trial; None
        without failures (EI alone, as before), with ``failure_model="none"``, or when every
        trial failed (nothing to contrast: proposals then avoid the failed points only)."""
        if self.config.failure_model == "none":
            return None
        done = [r for r in self.trials if r.state != "pending"]
        ok = np.array([r.state == "complete" and r.feasible for r in done])
        failed = len(done) - int(ok.sum())
        if failed == 0 or failed == len(done):
            if failed:
                self._say(
                    "every trial so far failed or was infeasible: no feasibility model, "
                    "failed points avoided"
                )
            self._feasibility = None
            return None
        if self._feasibility is not None and self._feasibility_at == len(done):
            return self._feasibility
        cfg, n = self.config, len(done)
        keep = None
        if self._feasibility is not None and not (
            n <= cfg.refit_until or n - self._feasibility_grid_at >= cfg.refit_every
        ):
            keep = self._feasibility.hyperparameters
        X = np.array([r.unit for r in done])
        with blas_threads(cfg.blas_threads):
            self._feasibility = FeasibilityClassifier(X, ok, keep)
        self._feasibility_at = n
        if keep is None:
            self._feasibility_grid_at = n
        self._say(
            f"feasibility model on {n - failed} feasible and {failed} failed or infeasible trials"
        )
        return self._feasibility

    def _say(self, message: str) -> None:
        """Log a change of the failure model's state once, not on every ask."""
        kind = message.split(" on ", maxsplit=1)[0]
        if kind != self._feasibility_said:
            self._feasibility_said = kind
            log.info("%s", message)

    def _choose(self, X: Array, f: Array, avoid: list[Array]) -> Array:
        """The best DIRECT centre not within ``min_distance`` of a pending or failed point."""
        order = np.argsort(f, kind="stable")
        if not avoid:
            return X[order[0]].copy()
        A = np.array(avoid)
        for k in order:
            if np.min(np.linalg.norm(A - X[k], axis=1)) > self.config.min_distance:
                return X[k].copy()
        return self._rng.uniform(0.0, 1.0, self.space.dim)

    def standardised(self) -> tuple[Array, float, float]:
        """Observations as the GP sees them: ``(y - mean) / sd``, with ``mean`` and ``sd``."""
        y = np.asarray(self._y, dtype=float)
        scale = float(np.max(np.abs(y))) if y.size else 0.0
        if scale > HUGE_VALUE:
            # Squares of values this large overflow (the sd, the GP's fit): standardise the
            # values divided by their largest magnitude instead, which only rescales.
            z = y / scale
            mean_z, sd_z = float(z.mean()), float(z.std())
            if sd_z <= 1e-12 * max(1.0, abs(mean_z)):
                return (z - mean_z), mean_z * scale, scale
            return (z - mean_z) / sd_z, mean_z * scale, sd_z * scale
        mean = float(y.mean())
        sd = float(y.std())
        if not math.isfinite(sd) or sd <= 1e-12 * max(1.0, abs(mean)):
            sd = 1.0
        return (y - mean) / sd, mean, sd

    def model(self) -> GaussianProcess:
        """The GP on every complete trial, refitting hyperparameters on schedule."""
        F, _, _ = self.standardised()
        X = np.asarray(self._X)
        n = len(F)
        cfg = self.config
        refit = (
            cfg.fit_hyperparameters
            and n >= 3
            and (n <= cfg.refit_until or n - self._fitted_at >= cfg.refit_every)
            and n != self._fitted_at
        )
        if refit:
            t = time.perf_counter()
            # Past a hundred trials the warm start is already near the optimum; random
            # restarts there would cost seconds for nothing.
            restarts = cfg.n_restarts if n <= cfg.restarts_until else 0
            with blas_threads(cfg.blas_threads):
                self.hyperparameters = fit_hyperparameters(
                    X, F, self.hyperparameters, self._fit_rng, cfg.bounds, restarts, self._prior
                )
            self.refit_seconds.append(time.perf_counter() - t)
            q = self.hyperparameters.lengthscales.shape[0]
            self.degenerate = degeneracy(self.hyperparameters.to_log(), cfg.bounds.log_box(q))
            if self.degenerate is not None:
                self.degenerate_fits += 1
                log.info("degenerate GP fit at %d trials: %s", n, self.degenerate)
            self._fitted_at = n
            self._gp = None
        gp = self._gp
        if gp is not None and gp.hyperparameters is self.hyperparameters and gp.n <= n:
            for i in range(gp.n, n):
                gp = gp.with_observation(X[i], float(F[i]))
            gp = gp.with_values(F)
        else:
            gp = GaussianProcess.fit(X, F, self.hyperparameters)
        self._gp = gp
        return gp
