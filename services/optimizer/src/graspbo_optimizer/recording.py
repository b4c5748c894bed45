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
                                   the hand's URDF primitives at the links' final pose
    world/contacts/points          contact points (green: force closure)
    world/contacts/normals         inward contact normals, ending at the contact
    world/contacts/friction_cones  8 friction-cone edges per contact (mu from the worker)
    world/pose/{commanded,executed}
                                   palm axes (x red, y green, z = approach blue)
    metrics/quality                observed quality per completed trial
    metrics/quality_noise_free     the simulator's noise-free quality, when it differs
    metrics/best_so_far            best observed quality when the trial completed
    metrics/acquisition/{log10_max_ei,log10_xi,log10_stop_threshold}
                                   EI of each proposal, its margin, the stop rule's bar
                                   (standardised units)
    metrics/hyperparameters/{lengthscale[/name],signal_variance,noise_variance}
    metrics/evaluation_s/<worker>  seconds the worker spent on the trial
    model/...                      1-D runs: GP mean, +-2 sigma band, EI and observations
                                   along the parameter (Figs 5-6); 2-D runs: heat maps
                                   model/{mean,sd,ei}/map with the observed points (Figs 7-9)
    events                         text log: run started or resumed, workers joined and lost,
                                   re-issued and failed trials, completions, stop and reason

The model maps are drawn when a trial is proposed by EI, every ``model_every``-th trial,
and once more when the run stops (at trial = number of trials), from the GP that proposed
it: the optimiser's hyperparameters, its pending trials as believers (see
:mod:`graspbo_optimizer.model_maps`). They never refit, so recording does not change a run.

``--resume`` does not rewrite the first file (the grasps in it are not in the journal): it
writes ``recording-2.rrd`` (then ``-3``, ...) with the same recording id, continuing the same
timelines. ``rerun runs/<run-id>/*.rrd`` opens them as one recording;
``rerun rrd merge runs/<run-id>/recording*.rrd -o all.rrd`` joins them into one file.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from graspbo_optimizer import grasp_scene
from graspbo_optimizer.gaussian_process import Hyperparameters
from graspbo_optimizer.model_maps import ModelMap, model_map, unit_grid
from graspbo_optimizer.observer import RunObserver

if TYPE_CHECKING:
    from graspbo_common.protocol import GraspData, TrialResult

    from graspbo_optimizer.optimizer import Optimizer

__all__ = ["RECORDING_NAME", "RerunRecorder", "recording_path"]

log = logging.getLogger("graspbo.recording")

RECORDING_NAME = "recording.rrd"
APPLICATION_ID = "graspbo"
GRID_1D = 201
GRID_2D = 41
AXIS_LENGTH_M = 0.03
NORMAL_LENGTH_M = 0.02
CONE_LENGTH_M = 0.015

# 1-D model canvas (Spatial2DView units; y grows downwards as in an image).
PLOT_W = 600.0
PLOT_H = 300.0
EI_TOP = 340.0
EI_H = 110.0

RED = (214, 39, 40)
BLUE = (31, 119, 180)
GREEN = (44, 160, 44)
ORANGE = (255, 127, 14)
GREY = (150, 150, 150)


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


def _rr() -> Any:
    import rerun

    return rerun


class RerunRecorder(RunObserver):
    """Writes the run to ``run_dir``'s recording file (and a live viewer, if asked)."""

    def __init__(
        self,
        run_dir: Path,
        model_every: int = 1,
        connect_url: str | None = None,
        assets: Path | None = None,
    ) -> None:
        if model_every < 1:
            from graspbo_common.errors import GraspboError

            raise GraspboError(f"--record-every must be >= 1, got {model_every}")
        self.run_dir = Path(run_dir)
        self.model_every = model_every
        self.connect_url = connect_url
        self.assets = assets
        self.path: Path | None = None
        self._rec: Any = None
        self._optimizer: Optimizer | None = None
        self._settings: Any = None
        self._hand: list[grasp_scene.HandPrimitive] = []
        # The best trial's grasp, redrawn when the run stops (the journal does not keep it).
        self._best_grasp: tuple[int, GraspData, bool] | None = None
        self._closed = False
        # Importing rerun (pyarrow) takes most of a second: do it while the workers start.
        self._import = threading.Thread(target=_rr, name="import-rerun", daemon=True)
        self._import.start()

    # ------------------------------------------------------------------ setup
    def run_started(self, settings: Any, optimizer: Optimizer) -> None:
        self._import.join()
        rr = _rr()
        self._settings = settings
        self._optimizer = optimizer
        self.path = recording_path(self.run_dir)
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=settings.run_id)
        sinks = [rr.FileSink(str(self.path))]
        if self.connect_url:
            sinks.append(rr.GrpcSink(self.connect_url))
        rec.set_sinks(*sinks, default_blueprint=self._blueprint(settings.space))
        rec.send_recording_name(settings.run_id)
        self._rec = rec
        self._time(len(optimizer.trials))
        self._static_styles(settings)
        if settings.space.dim == 2:
            for key in ("mean", "sd", "ei"):
                self._log_map_ticks(key, settings.space)
        if settings.objective.name == "grasp" and settings.objective.object is not None:
            self._log_scene(settings.objective.object)
        resumed = len(optimizer.trials)
        params = ", ".join(
            f"{p.name} in [{p.low:g}, {p.high:g}] {p.unit}".rstrip()
            for p in settings.space.parameters
        )
        what = settings.objective.name
        if settings.objective.object:
            what += f" {settings.objective.object}"
        if resumed:
            self._event(
                "INFO",
                f"run {settings.run_id} resumed after {resumed} trials "
                f"({optimizer.n_complete} complete) into {self.path.name}",
            )
        else:
            self._event(
                "INFO",
                f"run {settings.run_id} started: {what}, {params}; strategy {settings.strategy}, "
                f"seed {settings.seed}, budget {settings.max_trials} trials",
            )

    def _blueprint(self, space: Any) -> Any:
        import rerun.blueprint as rrb

        dim = space.dim

        scene = rrb.Spatial3DView(
            name="grasp (object frame)",
            origin="world",
            eye_controls=rrb.EyeControls3D(
                position=(0.06, -0.26, 0.14), look_target=(-0.03, 0.0, 0.0), eye_up=(0.0, 0.0, 1.0)
            ),
        )
        series = rrb.Vertical(
            rrb.TimeSeriesView(
                name="quality",
                origin="metrics",
                contents=[
                    "metrics/quality",
                    "metrics/quality_noise_free",
                    "metrics/best_so_far",
                ],
            ),
            rrb.Tabs(
                rrb.TimeSeriesView(name="acquisition (log10)", origin="metrics/acquisition"),
                rrb.TimeSeriesView(name="hyperparameters", origin="metrics/hyperparameters"),
                rrb.TimeSeriesView(name="evaluation time (s)", origin="metrics/evaluation_s"),
            ),
        )
        if dim == 1:
            model: Any = rrb.Spatial2DView(
                name="GP: mean ±2σ (red), EI (blue)",
                origin="model",
                visual_bounds=rrb.VisualBounds2D(
                    x_range=(-60.0, PLOT_W + 30.0), y_range=(-20.0, EI_TOP + EI_H + 60.0)
                ),
            )
        elif dim == 2:
            model = rrb.Horizontal(
                *(
                    rrb.Spatial2DView(name=title, origin=f"model/{key}")
                    for key, title in (("mean", "GP mean"), ("sd", "GP σ"), ("ei", "EI"))
                )
            )
        else:
            model = None
        right = rrb.Vertical(series, model, row_shares=[1, 1]) if model is not None else series
        left = rrb.Vertical(
            scene, rrb.TextLogView(name="events", origin="events"), row_shares=[3, 1]
        )
        return rrb.Blueprint(
            rrb.Horizontal(left, right, column_shares=[1, 1]),
            rrb.TimePanel(timeline="trial", state="collapsed"),
            collapse_panels=True,
        )

    def _static_styles(self, settings: Any) -> None:
        rr = _rr()
        rec = self._rec
        rec.log(
            "metrics/quality",
            rr.SeriesPoints(colors=[RED], names=["quality"], markers=["circle"], marker_sizes=[3]),
            static=True,
        )
        rec.log(
            "metrics/quality_noise_free",
            rr.SeriesPoints(
                colors=[GREY], names=["noise-free"], markers=["cross"], marker_sizes=[3]
            ),
            static=True,
        )
        rec.log(
            "metrics/best_so_far",
            rr.SeriesLines(colors=[(0, 0, 0)], names=["best so far"], widths=[2]),
            static=True,
        )
        for name, colour in (
            ("log10_max_ei", BLUE),
            ("log10_xi", ORANGE),
            ("log10_stop_threshold", GREY),
        ):
            rec.log(
                f"metrics/acquisition/{name}",
                rr.SeriesLines(colors=[colour], names=[name]),
                static=True,
            )

    def _log_scene(self, object_name: str) -> None:
        rr = _rr()
        root = self.assets or assets_dir()
        try:
            manifest = json.loads((root / "manifest.json").read_text())
            mesh_file = root / manifest["objects"][object_name]["mesh"]
            vertices, faces = grasp_scene.parse_obj(mesh_file.read_text())
            self._hand = grasp_scene.hand_primitives((root / manifest["hand"]).read_text())
        except (OSError, KeyError, ValueError) as exc:
            self._event("WARN", f"no 3-D scene: cannot read the assets in {root} ({exc})")
            return
        self._rec.log(
            "world/object",
            rr.Mesh3D(
                vertex_positions=vertices.astype(np.float32),
                triangle_indices=faces.astype(np.uint32),
                vertex_normals=grasp_scene.vertex_normals(vertices, faces).astype(np.float32),
                albedo_factor=(120, 170, 220, 255),
            ),
            static=True,
        )

    # ------------------------------------------------------------------ hooks
    def worker_joined(self, worker: str) -> None:
        self._now()
        self._event("INFO", f"worker {worker} joined")

    def worker_lost(self, worker: str, trial: int | None) -> None:
        self._now()
        busy = "" if trial is None else f" while running trial {trial}"
        self._event("WARN", f"worker {worker} lost{busy}")

    def trial_issued(
        self, trial: int, attempt: int, worker: str, reissue_reason: str | None
    ) -> None:
        if self._rec is None or self._optimizer is None:
            return
        self._time(trial)
        if reissue_reason is not None:
            self._event(
                "WARN", f"trial {trial} re-issued to {worker} (attempt {attempt}): {reissue_reason}"
            )
            return
        record = self._optimizer.trials[trial]
        proposal = record.proposal
        if proposal is None or proposal.source != "ei":
            return
        self._log_acquisition(proposal)
        if trial % self.model_every == 0:
            self._log_model(trial, proposal.xi, record.unit)

    def trial_completed(self, trial: int, result: TrialResult, optimizer: Optimizer) -> None:
        if self._rec is None:
            return
        rr = _rr()
        self._time(trial)
        rec = self._rec
        rec.log("metrics/quality", rr.Scalars(result.value))
        # Without noise the worker's noise-free value is the value itself: draw it once.
        if result.value_noise_free is not None and result.value_noise_free != result.value:
            rec.log("metrics/quality_noise_free", rr.Scalars(result.value_noise_free))
        best = optimizer.best
        if best is not None and best.value is not None:
            rec.log("metrics/best_so_far", rr.Scalars(best.value))
        rec.log(
            f"metrics/evaluation_s/{rr.escape_entity_path_part(result.worker_id)}",
            rr.Scalars(result.seconds),
        )
        d = result.diagnostics
        detail = ""
        if d:
            closure = "force closure" if d.get("force_closure") else "no force closure"
            detail = f", {d.get('n_contacts', 0)} contacts, {closure}"
            if d.get("collision"):
                detail += ", collision at the start pose"
        self._event(
            "DEBUG",
            f"trial {trial} on {result.worker_id}: quality {result.value:.5g}{detail} "
            f"({result.seconds:.3f} s)",
        )
        if result.grasp is not None:
            force_closure = bool(d.get("force_closure"))
            self._log_grasp(result.grasp, force_closure)
            if best is not None and best.trial == trial:
                self._best_grasp = (trial, result.grasp, force_closure)

    def trial_failed(self, trial: int, error: str, optimizer: Optimizer) -> None:
        if self._rec is None:
            return
        self._time(trial)
        self._event("ERROR", f"trial {trial} failed: {error}")

    def run_stopped(self, reason: str, summary: dict[str, Any]) -> None:
        if self._rec is None or self._optimizer is None:
            return
        n = len(self._optimizer.trials)
        self._time(n)
        if self._optimizer.strategy == "bo" and self._optimizer.n_complete >= 1:
            self._log_model(None, None, None)
        if self._best_grasp is not None:
            trial, grasp, force_closure = self._best_grasp
            self._log_grasp(grasp, force_closure)
            self._event("INFO", f"the scene shows the best grasp, trial {trial}")
        best = summary.get("best")
        told = ""
        if best is not None:
            params = ", ".join(f"{k}={v:.5g}" for k, v in best["params"].items())
            told = f"; best quality {best['value']:.5g} at trial {best['trial']} ({params})"
        c = summary.get("counts", {})
        self._event(
            "INFO",
            f"run stopped by {reason} after {c.get('trials', n)} trials "
            f"({c.get('complete', 0)} complete, {c.get('failed', 0)} failed, "
            f"{c.get('reissued', 0)} re-issued){told}",
        )

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._rec is not None:
            with contextlib.suppress(Exception):
                self._rec.flush(timeout_sec=10.0)
            self._rec.disconnect()

    # ------------------------------------------------------------- drawing
    def _time(self, trial: int) -> None:
        self._rec.set_time("trial", sequence=trial)
        self._rec.set_time("wall", timestamp=time.time())

    def _now(self) -> None:
        if self._rec is not None:
            self._rec.set_time("wall", timestamp=time.time())

    def _event(self, level: str, text: str) -> None:
        if self._rec is not None:
            self._rec.log("events", _rr().TextLog(text, level=level))

    def _log_acquisition(self, proposal: Any) -> None:
        rr = _rr()
        rec = self._rec
        hp = proposal.hyperparameters or {}
        values = {"log10_max_ei": _log10(proposal.max_ei), "log10_xi": _log10(proposal.xi)}
        if "signal_variance" in hp and self._optimizer is not None:
            bar = self._optimizer.config.stop_ei * math.sqrt(hp["signal_variance"])
            values["log10_stop_threshold"] = _log10(bar)
        for name, value in values.items():
            if value is not None:
                rec.log(f"metrics/acquisition/{name}", rr.Scalars(value))
        lengthscale = hp.get("lengthscale")
        if isinstance(lengthscale, list):
            for name, value in zip(self._settings.space.names, lengthscale, strict=False):
                rec.log(f"metrics/hyperparameters/lengthscale/{name}", rr.Scalars(value))
        elif lengthscale is not None:
            rec.log("metrics/hyperparameters/lengthscale", rr.Scalars(lengthscale))
        for name in ("signal_variance", "noise_variance"):
            if name in hp:
                rec.log(f"metrics/hyperparameters/{name}", rr.Scalars(hp[name]))

    def _log_grasp(self, grasp: GraspData, force_closure: bool) -> None:
        rr = _rr()
        rec = self._rec
        if self._hand and grasp.link_poses:
            boxes = grasp_scene.place_primitives(self._hand, grasp.link_poses, "box")
            rec.log(
                "world/hand/boxes",
                rr.Boxes3D(
                    centers=boxes.centres,
                    half_sizes=boxes.sizes / 2,
                    quaternions=boxes.quaternions,
                    colors=boxes.colors,
                    fill_mode="solid",
                ),
            )
            capsules = grasp_scene.place_primitives(self._hand, grasp.link_poses, "capsule")
            rec.log(
                "world/hand/capsules",
                rr.Capsules3D(
                    lengths=capsules.sizes[:, 1],
                    radii=capsules.sizes[:, 0],
                    translations=capsules.starts,
                    quaternions=capsules.quaternions,
                    colors=capsules.colors,
                    fill_mode="solid",
                ),
            )
            cylinders = grasp_scene.place_primitives(self._hand, grasp.link_poses, "cylinder")
            rec.log(
                "world/hand/cylinders",
                rr.Cylinders3D(
                    lengths=cylinders.sizes[:, 1],
                    radii=cylinders.sizes[:, 0],
                    centers=cylinders.centres,
                    quaternions=cylinders.quaternions,
                    colors=cylinders.colors,
                    fill_mode="solid",
                ),
            )
        points = np.asarray(grasp.contact_points, dtype=float).reshape(-1, 3)
        normals = np.asarray(grasp.contact_normals, dtype=float).reshape(-1, 3)
        colour = GREEN if force_closure else ORANGE
        rec.log(
            "world/contacts/points",
            rr.Points3D(
                points,
                radii=0.0025,
                colors=[colour],
                labels=list(grasp.contact_links),
                show_labels=False,
            ),
        )
        rec.log(
            "world/contacts/normals",
            rr.Arrows3D(
                origins=points - NORMAL_LENGTH_M * normals,
                vectors=NORMAL_LENGTH_M * normals,
                radii=0.0008,
                colors=[colour],
            ),
        )
        edges = grasp_scene.friction_cone_edges(normals, grasp.mu)
        if len(points):
            ends = points[:, None, :] - CONE_LENGTH_M * edges / np.linalg.norm(
                edges, axis=2, keepdims=True
            )
            spokes = np.stack([np.repeat(points[:, None, :], edges.shape[1], 1), ends], axis=2)
            strips = [*spokes.reshape(-1, 2, 3), *np.concatenate([ends, ends[:, :1]], axis=1)]
        else:
            strips = []
        rec.log(
            "world/contacts/friction_cones",
            rr.LineStrips3D(strips, radii=0.0003, colors=[(230, 200, 60)]),
        )
        for name, pose, alpha in (
            ("commanded", grasp.commanded_pose, 110),
            ("executed", grasp.executed_pose, 255),
        ):
            if len(pose) != 7:
                continue
            origins, vectors = grasp_scene.pose_axes(pose, AXIS_LENGTH_M)
            rec.log(
                f"world/pose/{name}",
                rr.Arrows3D(
                    origins=origins,
                    vectors=vectors,
                    radii=0.0012 if name == "executed" else 0.0008,
                    colors=[(220, 40, 40, alpha), (40, 180, 40, alpha), (40, 80, 220, alpha)],
                    labels=[name, "", ""],
                    show_labels=False,
                ),
            )

    def _model_inputs(
        self, exclude: int | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Complete trials (unit X, y) and the pending ones except the one just proposed."""
        assert self._optimizer is not None
        done = [r for r in self._optimizer.trials if r.state == "complete"]
        pending = [r for r in self._optimizer.trials if r.state == "pending" and r.trial != exclude]
        d = self._optimizer.space.dim
        X = np.array([r.unit for r in done], dtype=float).reshape(-1, d)
        y = np.array([r.value for r in done], dtype=float)
        P = np.array([r.unit for r in pending], dtype=float).reshape(-1, d)
        return X, y, P

    def _log_model(
        self, trial: int | None, xi: float | None, chosen: NDArray[np.float64] | None
    ) -> None:
        """The GP's maps; ``trial`` is the trial just proposed (None: the final model)."""
        opt = self._optimizer
        assert opt is not None
        d = opt.space.dim
        if d > 2:
            return
        X, y, P = self._model_inputs(exclude=trial)
        if len(y) == 0:
            return
        _, y_mean, y_sd = opt.standardised()
        hp: Hyperparameters = opt.hyperparameters
        if xi is None:
            from graspbo_optimizer.expected_improvement import exploration_margin
            from graspbo_optimizer.gaussian_process import GaussianProcess

            gp = GaussianProcess.fit(X, (y - y_mean) / y_sd, hp)
            xi = exploration_margin(
                opt.config.xi_mode, gp.quadratic_form(), gp.n, opt.config.xi_fixed
            )
        grid = unit_grid(d, GRID_1D if d == 1 else GRID_2D)
        maps = model_map(X, y, y_mean, y_sd, hp, xi, grid, P)
        if d == 1:
            self._log_model_1d(grid[:, 0], maps, X[:, 0], y, P[:, 0], chosen)
        else:
            self._log_model_2d(maps, X, P, chosen)

    def _log_model_1d(
        self,
        u: NDArray[np.float64],
        maps: ModelMap,
        x_obs: NDArray[np.float64],
        y_obs: NDArray[np.float64],
        x_pending: NDArray[np.float64],
        chosen: NDArray[np.float64] | None,
    ) -> None:
        """Figs 5-6 on a canvas: quality panel on top, EI panel below, shared x axis."""
        rr = _rr()
        rec = self._rec
        p = self._optimizer.space.parameters[0]  # type: ignore[union-attr]
        lower, upper = maps.mean - 2 * maps.sd, maps.mean + 2 * maps.sd
        lo = float(min(lower.min(), y_obs.min()))
        hi = float(max(upper.max(), y_obs.max()))
        pad = 0.05 * max(hi - lo, 1e-9)
        lo, hi = lo - pad, hi + pad

        def qy(q: NDArray[np.float64]) -> NDArray[np.float64]:
            return PLOT_H * (hi - q) / (hi - lo)

        ei_max = float(maps.ei.max())
        ei_scale = EI_H / ei_max if ei_max > 0 else 0.0
        x = PLOT_W * u
        rec.log(
            "model/band",
            rr.LineStrips2D(
                np.stack([np.column_stack([x, qy(lower)]), np.column_stack([x, qy(upper)])], 1),
                radii=PLOT_W / len(u),  # overlapping: the band reads as filled
                colors=[(250, 205, 205)],
                draw_order=1.0,
            ),
        )
        rec.log(
            "model/mean",
            rr.LineStrips2D(
                [np.column_stack([x, qy(maps.mean)])], radii=1.2, colors=[RED], draw_order=3.0
            ),
        )
        rec.log(
            "model/ei",
            rr.LineStrips2D(
                [np.column_stack([x, EI_TOP + EI_H - ei_scale * maps.ei])],
                radii=1.2,
                colors=[BLUE],
                draw_order=3.0,
            ),
        )
        rec.log(
            "model/observations",
            rr.Points2D(
                np.column_stack([PLOT_W * x_obs, qy(y_obs)]),
                radii=3.5,
                colors=[(150, 0, 0)],
                draw_order=4.0,
            ),
        )
        rec.log(
            "model/pending",
            rr.Points2D(
                np.column_stack([PLOT_W * x_pending, np.full(len(x_pending), PLOT_H)]),
                radii=4.0,
                colors=[GREY],
                draw_order=4.0,
            ),
        )
        marks = [] if chosen is None else [PLOT_W * float(chosen[0])]
        rec.log(
            "model/next",
            rr.LineStrips2D(
                [[(m, 0.0), (m, EI_TOP + EI_H)] for m in marks],
                radii=0.8,
                colors=[(20, 20, 20)],
                labels=["next" for _ in marks],
                draw_order=2.0,
            ),
        )
        # Frames and ticks, labelled in the parameter's and the quality's units.
        frames = [
            [(0, 0), (PLOT_W, 0), (PLOT_W, PLOT_H), (0, PLOT_H), (0, 0)],
            [
                (0, EI_TOP),
                (PLOT_W, EI_TOP),
                (PLOT_W, EI_TOP + EI_H),
                (0, EI_TOP + EI_H),
                (0, EI_TOP),
            ],
        ]
        rec.log("model/axes/frames", rr.LineStrips2D(frames, radii=0.6, colors=[(90, 90, 90)]))
        x_ticks = np.linspace(0.0, 1.0, 5)
        q_ticks = np.linspace(lo + pad, hi - pad, 4)
        tick_xy = [(PLOT_W * t, EI_TOP + EI_H + 14.0) for t in x_ticks]
        tick_xy += [(-34.0, float(qy(np.array([q]))[0])) for q in q_ticks]
        tick_xy += [(-34.0, EI_TOP), (-34.0, EI_TOP + EI_H)]
        labels = [f"{p.low + t * (p.high - p.low):.3g}" for t in x_ticks]
        labels += [f"{q:.3g}" for q in q_ticks]
        labels += [f"EI {ei_max:.2g}", "EI 0"]
        rec.log(
            "model/axes/ticks",
            rr.Points2D(tick_xy, radii=0.5, colors=[(90, 90, 90)], labels=labels, show_labels=True),
        )
        rec.log(
            "model/axes/title",
            rr.Points2D(
                [(PLOT_W / 2, EI_TOP + EI_H + 32.0)],
                radii=0.1,
                labels=[f"{p.name} ({p.unit})" if p.unit else p.name],
                show_labels=True,
            ),
        )

    def _log_model_2d(
        self,
        maps: ModelMap,
        X: NDArray[np.float64],
        P: NDArray[np.float64],
        chosen: NDArray[np.float64] | None,
    ) -> None:
        """Figs 7-9: heat maps (x: first parameter, y: second, growing upwards)."""
        rr = _rr()
        rec = self._rec
        n = GRID_2D

        def pixels(U: NDArray[np.float64]) -> NDArray[np.float64]:
            U = U.reshape(-1, 2)
            return np.column_stack([U[:, 0] * (n - 1) + 0.5, (1.0 - U[:, 1]) * (n - 1) + 0.5])

        for key, values, colormap in (
            ("mean", maps.mean, "viridis"),
            ("sd", maps.sd, "magma"),
            ("ei", maps.ei, "turbo"),
        ):
            image = values.reshape(n, n)[::-1].astype(np.float32)
            lo, hi = float(values.min()), float(values.max())
            if hi <= lo:
                hi = lo + 1e-12
            rec.log(
                f"model/{key}/map",
                rr.DepthImage(image, meter=1.0, colormap=colormap, depth_range=(lo, hi)),
            )
            rec.log(
                f"model/{key}/observed",
                rr.Points2D(pixels(X), radii=0.6, colors=[(255, 255, 255)], draw_order=10.0),
            )
            rec.log(
                f"model/{key}/pending",
                rr.Points2D(pixels(P), radii=0.6, colors=[GREY], draw_order=10.0),
            )
            rec.log(
                f"model/{key}/next",
                rr.Points2D(
                    pixels(np.zeros((0, 2)) if chosen is None else chosen),
                    radii=0.9,
                    colors=[RED],
                    draw_order=11.0,
                ),
            )

    def _log_map_ticks(self, key: str, space: Any) -> None:
        """Axis labels of a heat map (static): the parameters' bounds at the image's edges."""
        rr = _rr()
        p, q = space.parameters[:2]
        n = float(GRID_2D)
        # Label boxes keep their screen size: keep them clear of the image and of each other.
        positions = [
            (2.0, n + 4.0),
            (n - 2.0, n + 4.0),
            (n / 2, n + 9.0),
            (-9.0, n - 2.0),
            (-9.0, 2.0),
        ]
        labels = [
            f"{p.low:.3g}",
            f"{p.high:.3g}",
            f"x: {p.name}",
            f"{q.low:.3g}",
            f"{q.high:.3g}",
        ]
        self._rec.log(
            f"model/{key}/axes",
            rr.Points2D(positions, radii=0.05, labels=labels, show_labels=True),
            static=True,
        )
        self._rec.log(
            f"model/{key}/axes/y",
            rr.Points2D([(-9.0, n / 2)], radii=0.05, labels=[f"y: {q.name}"], show_labels=True),
            static=True,
        )


def _log10(value: float) -> float | None:
    """log10 of a positive finite value; None (nothing drawn) for 0, where EI underflowed."""
    return math.log10(value) if value > 0 and math.isfinite(value) else None
