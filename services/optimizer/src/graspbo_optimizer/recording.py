"""The run's Rerun recording: everything a run does, in one file a user can open.

:class:`RerunRecorder` is a :class:`~graspbo_optimizer.observer.RunObserver`; the optimiser
is the only writer (workers send their grasp data back in their replies). It writes
``runs/<run-id>/recording.rrd`` with recording id = run id, a default blueprint, and two
timelines: ``trial`` (the trial number) and ``wall`` (wall-clock time). Open it with
``rerun runs/<run-id>/recording.rrd``. ``--rerun-connect URL`` streams the same data live to
a viewer over gRPC while the file is still written.

Entity paths (object frame, metres)::

    world/object                   the object's mesh (static)
    world/hand/{boxes,capsules,cylinders}
                                   the run's hand (its URDF in assets/manifest.json's hands):
                                   its primitives at the links' final pose
    world/contacts/points          contact points (green: force closure), labelled by link
    world/contacts/normals         inward contact normals, ending at the contact
    world/contacts/friction_cones  8 friction-cone edges and their rim per contact
                                   (mu from the worker)
    world/pose                     commanded (faint) and executed palm axes
                                   (x red, y green, z = approach blue)
    metrics/quality                observed quality per completed trial
    metrics/quality_noise_free     the simulator's noise-free quality, when it differs
    metrics/best_so_far            best observed quality when the trial completed
    metrics/acquisition            log10 of the proposal's max EI, of its margin xi and of the
                                   stop rule's bar (standardised units)
    metrics/hyperparameters        log10 of the GP length scale(s), signal and noise variance
    metrics/evaluation_s/<worker>  seconds the worker spent on the trial
    model/{band,curves,observations,axes/...}
                                   1-D runs: GP mean, +-2 sigma band, EI and the next trial
                                   along the parameter, with the observations (Figs 5-6)
    model/{mean,sd,ei}/map, model/points
                                   2-D runs: heat maps of mean, sigma and EI with the observed
                                   (white), pending (grey) and next (red) points (Figs 7-9)
    model/{unscented_mean,unscented_ei}/map
                                   UBO runs (2-D): the unscented mean it reports its best by
                                   and the unscented EI its DIRECT maximised (1-D runs: both
                                   as curves in model/curves, orange and cyan)
    model/slice                    runs with d > 2: the same maps on a 2-D slice through the
                                   incumbent (two parameters span it, ``--record-slice``;
                                   the others held at the incumbent's values), with a label
                                   saying where, and the held values as AnyValues
    events                         text log: run started or resumed, workers joined and lost,
                                   re-issued and failed trials, completions, stop and reason

The model maps are drawn when a trial is proposed by EI, every ``model_every``-th trial,
and once more when the run stops (at trial = number of trials), from the GP that proposed
it: the optimiser's hyperparameters, its pending trials as believers (see
:mod:`graspbo_optimizer.model_maps`). They never refit, so recording does not change a run.
When the run stops the scene shows the reported grasp again (the best observation, or with
``--incumbent posterior_mean`` the observed point with the best posterior mean). With more
than two parameters each drawing is on the slice through the incumbent of that moment
(:meth:`Optimizer.incumbent`, the grasp the run would report; the box centre before any
trial is complete), so the slice moves with the incumbent.

Cost: the hooks run on the service's thread, after the trial's request has been sent, and
copy what they need (a few arrays, the worker's reply) onto a queue; the model maps are
computed there too, from a copy of the model (1-3 ms for a 31 x 31 map at 60 trials, while
the workers are busy; on another thread the same work would hold the interpreter lock when
a reply comes in and delay the next trial's dispatch). A feeder thread pickles each entry
(:mod:`.recording_messages`) down a pipe to a writer process (``python -m
graspbo_optimizer.rerun_writer``), which imports Rerun, draws and writes. It keeps the
normal CPU priority, so that on a busy machine it keeps up and the run does not wait for it
at the end (measured in ``docs/recording.md``). It starts when the first worker joins, so
its import (about half a second of CPU) does not slow the workers' start-up.
``close()`` waits until everything is written. If the writer fails it says why on stderr
and the run goes on without it; if the optimiser dies, the writer sees the pipe close and
finishes the file. Measured cost: ``bench/bench_recording.py``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pickle
import queue
import socket
import subprocess
import threading
import time
import urllib.parse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from graspbo_common.writable import write_atomically

from graspbo_optimizer.blas import blas_threads
from graspbo_optimizer.model_maps import GRID_1D, GRID_2D, ModelSnapshot, Slice, snapshot_map
from graspbo_optimizer.object_asset import OBJECT_ASSET
from graspbo_optimizer.observer import RunObserver
from graspbo_optimizer.recording_messages import (
    Acquisition,
    Completed,
    Entry,
    Event,
    Grasp,
    Message,
    Model,
    RunInfo,
    Start,
)
from graspbo_optimizer.writer_process import start_writer

if TYPE_CHECKING:
    from graspbo_common.protocol import GraspData, TrialResult
    from graspbo_common.space import ParameterSpace

    from graspbo_optimizer.optimizer import Optimizer

__all__ = [
    "RECORDING_NAME",
    "SLICE_NAME",
    "RerunRecorder",
    "assets_dir",
    "check_viewer",
    "incumbent_slice",
    "recording_path",
    "slice_axes",
]

log = logging.getLogger("graspbo.recording")

RECORDING_NAME = "recording.rrd"
# The slice pair a run was recorded on (``--record-slice``), kept beside the journal: it is
# how the run is drawn, not what it is, so a resume draws the same pair unless told another.
SLICE_NAME = "recording-slice.txt"
CLOSE_TIMEOUT_S = 60.0


def recording_path(run_dir: Path) -> Path:
    """``recording.rrd``, or the first free ``recording-<k>.rrd`` (k >= 2) on a resume."""
    path = run_dir / RECORDING_NAME
    k = 2
    while path.exists():
        path = run_dir / f"recording-{k}.rrd"
        k += 1
    return path


def assets_dir() -> Path:
    """``$GRASPBO_ASSETS`` if set, else the repository's ``assets/`` (found upwards)."""
    env = os.environ.get("GRASPBO_ASSETS")
    if env:
        return Path(env)
    for parent in Path(__file__).resolve().parents:
        if (parent / "assets" / "manifest.json").is_file():
            return parent / "assets"
    return Path.cwd() / "assets"


def slice_axes(space: ParameterSpace, names: str | None = None) -> tuple[int, int] | None:
    """The two parameters (indices, x then y) whose plane the model maps of a run with more
    than two parameters are drawn on: ``names`` (``--record-slice NAME,NAME``) or, without
    it, the first two of the space; None for a 1-D or 2-D run, drawn whole.

    GraspboError for a pair on a 1-D or 2-D run, an unknown or repeated name, or not two."""
    from graspbo_common.errors import GraspboError

    known = ", ".join(space.names)
    if names is None:
        return (0, 1) if space.dim > 2 else None
    if space.dim <= 2:
        raise GraspboError(
            f"--record-slice {names}: this run has {space.dim} parameter"
            f"{'s' if space.dim > 1 else ''} ({known}), drawn whole; a slice is for runs "
            "with more than two: drop --record-slice"
        )
    pair = [n.strip() for n in names.split(",")]
    if len(pair) != 2 or not all(pair):
        raise GraspboError(
            f"--record-slice {names}: expected two parameter names, NAME,NAME, of {known}"
        )
    unknown = [n for n in pair if n not in space.names]
    if unknown:
        raise GraspboError(
            f"--record-slice {names}: unknown parameter {unknown[0]!r}: expected two of {known}"
        )
    if pair[0] == pair[1]:
        raise GraspboError(
            f"--record-slice {names}: {pair[0]} twice: expected two different parameters of {known}"
        )
    return space.names.index(pair[0]), space.names.index(pair[1])


def incumbent_slice(optimizer: Optimizer, axes: tuple[int, int]) -> Slice:
    """The slice spanned by ``axes`` through the optimiser's incumbent now (the grasp it
    would report, :meth:`Optimizer.incumbent`), or through the box centre while no trial is
    complete."""
    # The observed rule reads a field; a model's rule (posterior or unscented mean) costs a
    # fit on the complete trials (on the optimiser's BLAS threads), a fraction of the maps'.
    chosen = optimizer.incumbent()
    if chosen is None:
        return Slice(axes, np.full(optimizer.space.dim, 0.5))
    return Slice(axes, np.array(chosen.unit, dtype=float), chosen.trial)


def check_viewer(url: str, timeout_s: float = 2.0) -> None:
    """GraspboError unless ``url`` is a Rerun gRPC URL with something listening on it.

    Rerun would otherwise retry in the background and give up only when the run ends.
    """
    from graspbo_common.errors import GraspboError

    parts = urllib.parse.urlsplit(url)
    if parts.scheme not in ("rerun", "rerun+http", "rerun+https") or parts.path != "/proxy":
        raise GraspboError(
            f"--rerun-connect {url!r} is not a Rerun viewer URL: expected "
            "rerun+http://HOST:PORT/proxy (a viewer started with `rerun` listens on "
            "rerun+http://127.0.0.1:9876/proxy)"
        )
    port = parts.port or (443 if parts.scheme == "rerun+https" else 9876)
    try:
        socket.create_connection((parts.hostname or "127.0.0.1", port), timeout=timeout_s).close()
    except OSError as exc:
        raise GraspboError(
            f"no Rerun viewer at {url} ({exc}): start one with `rerun --port {port}` "
            "(or `rerun --serve-web` on a machine without a display), or drop --rerun-connect"
        ) from None


class RerunRecorder(RunObserver):
    """Records the run into ``run_dir`` (and a live viewer at ``connect_url``, if given)."""

    def __init__(
        self,
        run_dir: Path,
        model_every: int = 1,
        connect_url: str | None = None,
        assets: Path | None = None,
        on_writer_started: Callable[[int], None] | None = None,
        slice_names: str | None = None,
    ) -> None:
        """``on_writer_started(pid)`` is called (from the feeder thread) once the writer
        process runs, so that a launcher can list it with the processes it started;
        ``slice_names`` (``NAME,NAME``) picks the slice of a run with d > 2 parameters
        (default: the first two; :func:`slice_axes`)."""
        if model_every < 1:
            from graspbo_common.errors import GraspboError

            raise GraspboError(f"--record-every must be >= 1, got {model_every}")
        if connect_url is not None:
            check_viewer(connect_url)
        self.run_dir = Path(run_dir)
        self.model_every = model_every
        self.connect_url = connect_url
        self.assets = assets or assets_dir()
        self.path: Path | None = None
        self._optimizer: Optimizer | None = None
        # The reported trial's grasp, redrawn when the run stops (the journal does not keep
        # it): the best observation's, or every grasp when a model (posterior or unscented
        # mean) picks the trial at the end.
        self._grasps: dict[int, tuple[GraspData, bool]] = {}
        self._queue: queue.SimpleQueue[Entry | None] = queue.SimpleQueue()
        self._failed = threading.Event()
        self._closed = False
        # Why the recording is not whole, once closed (None: it is, or there is none).
        self.failure: str | None = None
        self._writer: subprocess.Popen[bytes] | None = None
        self._on_writer_started = on_writer_started
        self._config: Any = None
        self.slice_names = slice_names
        self._slice_axes: tuple[int, int] | None = None
        self._run_id: str | None = None
        # The writer starts when the first worker has joined: its import of Rerun (about
        # half a second of CPU) then never competes with the workers' own start-up.
        self._go = threading.Event()
        self._feeder = threading.Thread(target=self._feed, name="rerun-feeder", daemon=True)
        self._feeder.start()

    def _kept_slice(self) -> str | None:
        """The pair an earlier part of this run was recorded on, or None."""
        try:
            return (self.run_dir / SLICE_NAME).read_text().strip() or None
        except (OSError, UnicodeDecodeError):
            return None

    def _keep_slice(self, names: str) -> None:
        failure = write_atomically(self.run_dir / SLICE_NAME, f"{names}\n".encode())
        if failure is not None:
            log.warning(
                "cannot keep the slice pair in %s (%s): a resume draws the default pair unless "
                "--record-slice is given again",
                self.run_dir / SLICE_NAME,
                failure,
            )

    # ------------------------------------------------------------------ hooks
    def run_started(self, settings: Any, optimizer: Optimizer) -> None:
        self._optimizer = optimizer
        self._run_id = settings.run_id
        from graspbo_common.errors import GraspboError

        # Maps along one parameter, over two, or on a slice through the incumbent.
        names = self.slice_names or self._kept_slice()
        try:
            self._slice_axes = slice_axes(settings.space, names)
        except GraspboError as exc:  # the launchers check it first: this is a library caller
            log.warning("%s; the slice is drawn over the first two", exc)
            self._slice_axes = slice_axes(settings.space)
        else:
            if self.slice_names is not None:
                self._keep_slice(self.slice_names)
        self.path = recording_path(self.run_dir)
        trials = len(optimizer.trials)
        config = self._config = optimizer.config
        objective = settings.objective
        run = RunInfo(
            run_id=settings.run_id,
            object=objective.object if objective.name == "grasp" else None,
            object_mesh=self.run_dir / OBJECT_ASSET if objective.object_sha256 else None,
            stop_ei=config.stop_ei,
            ard=config.uses_ard(settings.space.dim),
            grid_2d=GRID_2D,
            unscented=optimizer.sigma_points is not None,
            slice_axes=self._slice_axes,
            hand=objective.hand,
        )
        self._put(trials, Start(self.path, run, settings.space, self.connect_url, self.assets))
        self._put(
            trials, Event("INFO", _start_text(settings, self.path, trials, optimizer.n_complete))
        )

    def worker_joined(self, worker: str) -> None:
        self._go.set()
        short = self._short(worker)
        named = worker if short == worker else f"{short} ({worker})"
        self._put(None, Event("INFO", f"worker {named} joined"))

    def worker_lost(self, worker: str, trial: int | None) -> None:
        busy = "" if trial is None else f" while running trial {trial}"
        self._put(None, Event("WARN", f"worker {self._short(worker)} lost{busy}"))

    def trial_issued(
        self, trial: int, attempt: int, worker: str, reissue_reason: str | None
    ) -> None:
        if self._optimizer is None:
            return
        if reissue_reason is not None:
            text = (
                f"trial {trial} re-issued to {self._short(worker)} (attempt {attempt}): "
                f"{reissue_reason}"
            )
            self._put(trial, Event("WARN", text))
            return
        record = self._optimizer.record(trial)
        proposal = record.proposal
        if proposal is None or proposal.source != "ei":
            return
        self._put(trial, Acquisition(proposal.max_ei, proposal.xi, proposal.hyperparameters or {}))
        if trial % self.model_every == 0:
            self._put(trial, Model(self._drawing(self._snapshot(trial, proposal.xi, record.unit))))

    def trial_completed(self, trial: int, result: TrialResult, optimizer: Optimizer) -> None:
        best = optimizer.best
        self._put(
            trial,
            Completed(
                trial, result, None if best is None else best.value, self._short(result.worker_id)
            ),
        )
        if result.grasp is None:
            return
        force_closure = bool(result.diagnostics.get("force_closure"))
        if optimizer.incumbent_rule != "observed":
            self._grasps[trial] = (result.grasp, force_closure)
        elif best is not None and best.trial == trial:
            self._grasps = {trial: (result.grasp, force_closure)}

    def trial_failed(self, trial: int, error: str, optimizer: Optimizer) -> None:
        self._put(trial, Event("ERROR", f"trial {trial} failed: {error}"))

    def run_stopped(self, reason: str, summary: dict[str, Any]) -> None:
        if self._optimizer is None:
            return
        n = len(self._optimizer.trials)
        if self._optimizer.strategy != "random" and self._optimizer.n_complete >= 1:
            self._put(n, Model(self._drawing(self._snapshot(n, None, None))))
        best, chosen = summary.get("best"), summary.get("incumbent") or summary.get("best")
        if chosen is not None and chosen["trial"] in self._grasps:
            grasp, force_closure = self._grasps[chosen["trial"]]
            self._put(n, Grasp(grasp, force_closure))
            which = "best" if chosen.get("rule", "observed") == "observed" else "reported"
            text = f"the scene shows the {which} grasp, trial {chosen['trial']}"
            self._put(n, Event("INFO", text))
        told = ""
        if best is not None:
            params = ", ".join(f"{k}={v:.5g}" for k, v in best["params"].items())
            told = f"; best quality {best['value']:.5g} at trial {best['trial']} ({params})"
        if chosen is not None and best is not None and chosen["trial"] != best["trial"]:
            params = ", ".join(f"{k}={v:.5g}" for k, v in chosen["params"].items())
            told += (
                f"; reported (best {chosen['rule'].replace('_', ' ')}) quality "
                f"{chosen['value']:.5g} at trial "
                f"{chosen['trial']} ({params})"
            )
        c = summary.get("counts", {})
        text = (
            f"run stopped by {reason} after {c.get('trials', n)} trials "
            f"({c.get('complete', 0)} complete, {c.get('failed', 0)} failed, "
            f"{c.get('reissued', 0)} re-issued){told}"
        )
        self._put(n, Event("INFO", text))

    def close(self) -> None:
        """Write out everything queued (waits for it) and end the writer process."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        self._go.set()
        self._feeder.join(timeout=CLOSE_TIMEOUT_S)
        if self._writer is None:
            return
        try:
            self._writer.wait(timeout=CLOSE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            log.warning(
                "the Rerun writer was still busy with %s after %g s: stopped",
                self.path,
                CLOSE_TIMEOUT_S,
            )
            self._writer.kill()
            self._writer.wait()
        if self._writer.returncode != 0 and not self._failed.is_set():
            # Named in the run's own message (self.failure, below); its reason is the writer's.
            log.info("the Rerun writer exited %s", self._writer.returncode)
        if self._writer.returncode != 0 or self._failed.is_set():
            written = self.path is not None and self.path.exists()
            self.failure = (
                f"the recording {self.path} is incomplete (its writer failed)"
                if written
                else f"no recording was written: its writer failed before creating {self.path}"
            )

    # ---------------------------------------------------------------- helpers
    def _put(self, trial: int | None, message: Message) -> None:
        if not self._closed and not self._failed.is_set():
            self._queue.put(Entry(message, time.time(), trial))

    def _short(self, worker: str) -> str:
        """A worker's name without the run id that launched workers carry (``<run>-w1`` is
        ``w1``), so that event lines keep to what differs."""
        return short_worker_name(worker, self._run_id)

    def _snapshot(self, trial: int, xi: float | None, chosen: Any) -> ModelSnapshot:
        """Copies of what the GP knew when ``trial`` was proposed: the optimiser moves on."""
        opt = self._optimizer
        assert opt is not None
        d = opt.space.dim
        records = opt.trials
        done = [r for r in records if r.state == "complete"]
        pending = [r for r in records if r.state == "pending" and r.trial != trial]
        y = np.array([r.value for r in done], dtype=float)
        y_mean, y_sd = (0.0, 1.0) if len(y) == 0 else opt.standardised()[1:]
        return ModelSnapshot(
            trial=trial,
            X=np.array([r.unit for r in done], dtype=float).reshape(-1, d),
            y=y,
            P=np.array([r.unit for r in pending], dtype=float).reshape(-1, d),
            y_mean=y_mean,
            y_sd=y_sd,
            hyperparameters=opt.hyperparameters,
            xi=xi,
            chosen=None if chosen is None else np.array(chosen, dtype=float),
            sigma=opt.sigma_points,
            alpha=opt.config.ubo_alpha,
            trials=tuple(r.trial for r in done),
            degenerate=opt.degenerate,
            slice_at=None if self._slice_axes is None else incumbent_slice(opt, self._slice_axes),
        )

    def _drawing(self, snap: ModelSnapshot) -> dict[str, Any]:
        """The maps of a model snapshot, for the writer to draw."""
        config = self._config
        # One BLAS thread, as the optimiser: more only fight over the workers' cores.
        with blas_threads(config.blas_threads):
            grid, maps = snapshot_map(snap, config.xi_mode, config.xi_fixed)
        extra: dict[str, Any] = {}
        if maps.unscented_mean is not None:
            extra = {"unscented_mean": maps.unscented_mean, "unscented_ei": maps.unscented_ei}
        if snap.slice_at is not None:
            # Where the maps are: the pair that spans them and the point they pass through.
            cut = snap.slice_at
            extra["slice"] = {
                "axes": cut.axes,
                "through": cut.through,
                "incumbent": cut.incumbent,
            }
        return {
            "n": GRID_1D if grid.shape[1] == 1 else GRID_2D,
            "mean": maps.mean,
            "sd": maps.sd,
            "ei": maps.ei,
            **extra,
            "X": snap.X,
            "y": snap.y,
            "trials": snap.trials,
            # A fit on a bound (or all noise) draws flat, meaningless maps: the view says so.
            "degenerate": snap.degenerate,
            "P": snap.P,
            "chosen": snap.chosen,
        }

    def _feed(self) -> None:
        """The feeder thread: pickle each queued entry down the writer's stdin."""
        self._go.wait()
        self._writer = start_writer()
        if self._on_writer_started is not None:
            try:
                self._on_writer_started(self._writer.pid)
            except Exception:
                log.exception("could not announce the Rerun writer's PID")
        pipe = self._writer.stdin
        assert pipe is not None
        try:
            while (item := self._queue.get()) is not None:
                pickle.dump(item, pipe, protocol=pickle.HIGHEST_PROTOCOL)
                # Unflushed entries would reach a live viewer only at the end.
                pipe.flush()
        except (BrokenPipeError, OSError) as exc:
            log.warning("the Rerun writer stopped (%s): the run goes on without a recording", exc)
            self._failed.set()
        except Exception:
            log.exception("the recording failed: the run goes on without it")
            self._failed.set()
        finally:
            with contextlib.suppress(OSError):
                pipe.close()


def short_worker_name(worker: str, run_id: str | None) -> str:
    """``w1`` for a worker id ``<a suffix of the run id>-w1``; any other id unchanged."""
    prefix, dash, tail = worker.rpartition("-")
    if dash and prefix and tail and run_id and run_id.endswith(prefix):
        return tail
    return worker


def _start_text(settings: Any, path: Path, resumed: int, complete: int) -> str:
    if resumed:
        return (
            f"run {settings.run_id} resumed after {resumed} trials ({complete} complete) "
            f"into {path.name}"
        )
    what = settings.objective.name
    if settings.objective.object:
        what += f" {settings.objective.object}"
    params = ", ".join(
        f"{p.name} in [{p.low:g}, {p.high:g}] {p.unit}".rstrip() for p in settings.space.parameters
    )
    return (
        f"run {settings.run_id} started: {what}, {params}; strategy {settings.strategy}, "
        f"seed {settings.seed}, budget {settings.max_trials} trials"
    )
