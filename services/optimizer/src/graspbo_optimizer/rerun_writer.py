"""Drawing a run into a Rerun recording stream: the Rerun side of :mod:`.recording`.

:class:`RerunWriter` turns what the recorder's hooks captured (plain values and arrays,
never the live optimiser) into Rerun archetypes. It runs in its own process,
``python -m graspbo_optimizer.rerun_writer``, started by the recorder: :func:`main` reads
pickled :class:`~.recording_messages.Entry` objects from stdin until the pipe closes, then
flushes the file. Entity paths and timelines are documented in
:mod:`graspbo_optimizer.recording`.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import pickle
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from graspbo_optimizer import grasp_scene
from graspbo_optimizer.recording_labels import (
    axis_title,
    colormap_srgb,
    legend_value,
    physical_text,
    tick_label,
    trial_name,
)
from graspbo_optimizer.recording_layout import (
    EI_H,
    EI_TOP,
    PLOT_H,
    PLOT_W,
    SLICE_LABEL_Y,
    ColourMap,
    blueprint,
    map_kinds,
)
from graspbo_optimizer.recording_messages import (
    Acquisition,
    Completed,
    Entry,
    Event,
    Grasp,
    Model,
    RunInfo,
    Start,
)

if TYPE_CHECKING:
    from graspbo_common.protocol import GraspData, TrialResult
    from graspbo_common.space import ParameterSpace


__all__ = ["APPLICATION_ID", "RerunWriter", "main"]

log = logging.getLogger("graspbo.recording")

APPLICATION_ID = "graspbo"
AXIS_LENGTH_M = 0.03
# Contact glyphs in units of the object's size (its largest vertex distance from the
# origin): seen from the default camera, which frames the object, whatever its size.
NORMAL_LENGTH = 0.45
NORMAL_RADIUS = 0.025
CONE_LENGTH = 0.3
CONE_RADIUS = 0.012
POINT_RADIUS = 0.06
DEFAULT_SIZE_M = 0.05  # a scene without an object mesh

# 2-D heat maps (in grid cells): colour bar beside each map, ticks along both axes.
LEGEND_GAP = 1.5
LEGEND_W = 1.5
LEGEND_STEPS = 32
TICKS = 5

RED = (214, 39, 40)
BLUE = (31, 119, 180)
CYAN = (23, 190, 207)
GREEN = (44, 160, 44)
ORANGE = (255, 127, 14)
GREY = (150, 150, 150)
YELLOW = (255, 221, 0)  # the incumbent on a slice's maps
BLACK = (0, 0, 0)
WHITE = (255, 255, 255)
DARK = (40, 40, 40)  # label text on the viewer's light label boxes
AXES = (90, 90, 90)
OBJECT = (120, 170, 220, 110)  # see-through: the normals and cones point into it
CONE = (230, 200, 60)
BAND = (250, 205, 205)  # the 1-D model's +-2 sigma band
OBSERVED_1D = (150, 0, 0)
NEXT_1D = (20, 20, 20)


class RerunWriter:
    """One recording stream: a file sink, and a live gRPC sink if ``connect_url`` is set."""

    def __init__(
        self,
        path: Path,
        run: RunInfo,
        space: ParameterSpace,
        connect_url: str | None,
        assets: Path,
    ) -> None:
        self.path = path
        self.space = space
        self.run = run
        self.assets = assets
        self._hand: list[grasp_scene.HandPrimitive] = []
        self._object_size = DEFAULT_SIZE_M
        self._notice = False  # a degenerate-model notice is on screen
        # The parameters along the maps' x and y: the two of a 2-D run, a slice's pair.
        self._axes = (0, 1) if space.dim == 2 else run.slice_axes
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=run.run_id)
        sinks: list[Any] = [rr.FileSink(str(path))]
        if connect_url:
            sinks.append(rr.GrpcSink(connect_url))
        self._live = bool(connect_url)
        rec.set_sinks(*sinks, default_blueprint=blueprint(self.run, space))
        rec.send_recording_name(run.run_id)
        self._rec = rec
        self._static_styles()
        if space.dim == 1:
            self._log_axes_1d()
        if self._axes is not None:
            for key, _, colormap in self._map_kinds():
                self._log_map_ticks(key, space)
                self._log_map_legend(key, colormap)
        if run.object is not None:
            self._log_scene(run.object, run.object_mesh, run.hand)

    # ----------------------------------------------------------------- entries
    def at(self, trial: int | None, wall: float) -> None:
        """Set both timelines; ``trial`` None keeps the last trial (events between trials)."""
        if trial is not None:
            self._rec.set_time("trial", sequence=trial)
        self._rec.set_time("wall", timestamp=wall)

    def event(self, level: str, text: str) -> None:
        self._rec.log("events", rr.TextLog(text, level=level))

    def completed(self, trial: int, result: TrialResult, best: float | None, worker: str) -> None:
        """One completed trial; ``worker``: the worker's short name (its id without the run's)."""
        rec = self._rec
        rec.log("metrics/quality", rr.Scalars(result.value))
        # Without noise the worker's noise-free value is the value itself: draw it once.
        if result.value_noise_free is not None and result.value_noise_free != result.value:
            rec.log("metrics/quality_noise_free", rr.Scalars(result.value_noise_free))
        if best is not None:
            rec.log("metrics/best_so_far", rr.Scalars(best))
        rec.log(
            f"metrics/evaluation_s/{rr.escape_entity_path_part(worker)}",
            rr.Scalars(result.seconds),
        )
        d = result.diagnostics
        detail = ""
        if d:
            closure = "force closure" if d.get("force_closure") else "no force closure"
            detail = f", {closure}, {d.get('n_contacts', 0)} contacts"
            if d.get("collision"):
                detail += f", start pose backed off {1000 * float(d.get('backoff_m', 0.0)):.1f} mm"
        # What a reader scans for first: the trial, its quality and whether it held.
        self.event(
            "INFO",
            f"trial {trial}: quality {result.value:.4g}{detail} ({worker}, {result.seconds:.3f} s)",
        )
        if result.grasp is not None:
            self.grasp(result.grasp, bool(d.get("force_closure")))

    def acquisition(self, max_ei: float, xi: float, hyperparameters: dict[str, Any]) -> None:
        """One row of the acquisition and one of the hyperparameters (one entity each: a
        log call costs far more than a value)."""
        hp = hyperparameters
        bar = (
            self.run.stop_ei * math.sqrt(hp["signal_variance"])
            if "signal_variance" in hp
            else math.nan
        )
        self._rec.log("metrics/acquisition", rr.Scalars([_log10(max_ei), _log10(xi), _log10(bar)]))
        if hp:
            lengthscale = hp.get("lengthscale", math.nan)
            ls = lengthscale if isinstance(lengthscale, list) else [lengthscale]
            # log10: the length scales (~0.1-10), signal (~1-100) and noise variance (1e-6 and
            # up) on one linear axis would flatten all but the largest.
            values = [*ls, hp.get("signal_variance", math.nan), hp.get("noise_variance", math.nan)]
            self._rec.log("metrics/hyperparameters", rr.Scalars([_log10(v) for v in values]))

    def model(self, drawing: dict[str, Any]) -> None:
        """The GP's maps (Figs 5-9), computed by the recorder: ``mean``, ``sd`` and ``ei`` on
        the grid, observed ``X``, ``y``, pending ``P`` (unit cube) and the ``chosen`` point;
        for d > 2 the grid is on ``slice``: its ``axes``, the point it passes ``through`` and
        that point's trial, ``incumbent``."""
        X, P, chosen = drawing["X"], drawing["P"], drawing["chosen"]
        if self.space.dim == 1:
            self._log_model_1d(drawing, X[:, 0], drawing["y"], P[:, 0], chosen)
        else:
            self._log_model_2d(drawing, X, P, chosen)
            if "slice" in drawing:
                self._log_slice(drawing["slice"], int(drawing["n"]))

    def close(self) -> bool:
        """Flush and disconnect; False if the file is incomplete."""
        complete = True
        try:
            self._rec.flush(timeout_sec=30.0)
        except RuntimeError as exc:
            # Only a live viewer that went away leaves the file whole; Rerun names its file
            # sink's failure (a full disk) "File-writer ...".
            if self._live and "file-writer" not in str(exc).lower():
                log.warning(
                    "the live viewer did not get everything (%s); %s is complete", exc, self.path
                )
            else:
                # The optimiser's own message names the incomplete file (the writer's exit
                # status tells it): here only the engine's reason, for --log-level DEBUG.
                log.debug("the recording %s is incomplete: %s", self.path, exc)
                complete = False
        self._rec.disconnect()
        if complete:
            problem = optimize_file(self.path)
            if problem is not None:
                # The file as written is whole: only slower to open.
                log.warning("kept %s as written, not compacted: %s", self.path, problem)
        return complete

    # ---------------------------------------------------------------- drawing
    def _map_kinds(self) -> list[tuple[str, str, ColourMap]]:
        return map_kinds(self.run.unscented)

    def _static_styles(self) -> None:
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
            rr.SeriesLines(colors=[BLACK], names=["best so far"], widths=[2]),
            static=True,
        )
        rec.log(
            "metrics/acquisition",
            rr.SeriesLines(
                colors=[BLUE, ORANGE, GREY],
                names=["log10 max EI", "log10 ξ", "log10 stop threshold"],
            ),
            static=True,
        )
        names = (
            [f"log10 length scale {n}" for n in self.space.names]
            if self.run.ard
            else ["log10 length scale"]
        )
        rec.log(
            "metrics/hyperparameters",
            rr.SeriesLines(
                colors=[*_shades(GREEN, len(names)), RED, GREY],
                names=[*names, "log10 signal variance", "log10 noise variance"],
            ),
            static=True,
        )

    def _log_scene(self, object_name: str, object_mesh: Path | None, hand: str) -> None:
        root = self.assets
        try:
            manifest = json.loads((root / "manifest.json").read_text())
            mesh_file = object_mesh or root / manifest["objects"][object_name]["mesh"]
            vertices, faces = grasp_scene.parse_obj(mesh_file.read_text())
            # A manifest from before the hands map names only the default hand's URDF.
            urdf = manifest.get("hands", {"barrett": manifest.get("hand")})[hand]
            self._hand = grasp_scene.hand_primitives((root / urdf).read_text())
        except (OSError, KeyError, TypeError, ValueError) as exc:
            self.event("WARN", f"no 3-D scene: cannot read the assets in {root} ({exc})")
            return
        self._object_size = float(np.linalg.norm(vertices, axis=1).max()) or DEFAULT_SIZE_M
        self._rec.log(
            "world/object",
            rr.Mesh3D(
                vertex_positions=vertices.astype(np.float32),
                triangle_indices=faces.astype(np.uint32),
                vertex_normals=grasp_scene.vertex_normals(vertices, faces).astype(np.float32),
                albedo_factor=OBJECT,
            ),
            static=True,
        )

    def grasp(self, grasp: GraspData, force_closure: bool) -> None:
        """The hand at its final pose, the contacts, their normals and friction cones."""
        if self._hand and grasp.link_poses:
            self._log_hand(grasp.link_poses)
        self._log_contacts(grasp, GREEN if force_closure else ORANGE)
        self._log_palm_axes(grasp)

    def _log_hand(self, link_poses: Any) -> None:
        """The hand's URDF primitives at the links' poses."""
        rec = self._rec
        boxes = grasp_scene.place_primitives(self._hand, link_poses, "box")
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
        capsules = grasp_scene.place_primitives(self._hand, link_poses, "capsule")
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
        cylinders = grasp_scene.place_primitives(self._hand, link_poses, "cylinder")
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

    def _log_contacts(self, grasp: GraspData, colour: tuple[int, int, int]) -> None:
        """Contact points, their inward normals and friction cones, pointing into the object."""
        rec = self._rec
        points = np.asarray(grasp.contact_points, dtype=float).reshape(-1, 3)
        normals = np.asarray(grasp.contact_normals, dtype=float).reshape(-1, 3)
        size = self._object_size
        rec.log(
            "world/contacts/points",
            rr.Points3D(
                points,
                radii=POINT_RADIUS * size,
                colors=[colour],
                labels=list(grasp.contact_links),
                show_labels=False,
            ),
        )
        rec.log(
            "world/contacts/normals",
            rr.Arrows3D(
                origins=points,
                vectors=NORMAL_LENGTH * size * normals,
                radii=NORMAL_RADIUS * size,
                colors=[colour],
            ),
        )
        edges = grasp_scene.friction_cone_edges(normals, grasp.mu)
        if len(points):
            ends = points[:, None, :] + CONE_LENGTH * size * edges / np.linalg.norm(
                edges, axis=2, keepdims=True
            )
            spokes = np.stack([np.repeat(points[:, None, :], edges.shape[1], 1), ends], axis=2)
            strips = [*spokes.reshape(-1, 2, 3), *np.concatenate([ends, ends[:, :1]], axis=1)]
        else:
            strips = []
        rec.log(
            "world/contacts/friction_cones",
            rr.LineStrips3D(strips, radii=CONE_RADIUS * size, colors=[CONE]),
        )

    def _log_palm_axes(self, grasp: GraspData) -> None:
        """Commanded (faint) and executed palm axes in one entity: x red, y green, z blue."""
        rec = self._rec
        origins, vectors, colours, radii, labels = [], [], [], [], []
        for name, pose, alpha, radius in (
            ("commanded", grasp.commanded_pose, 110, 0.0008),
            ("executed", grasp.executed_pose, 255, 0.0012),
        ):
            if len(pose) != 7:
                continue
            o, v = grasp_scene.pose_axes(pose, AXIS_LENGTH_M)
            origins.append(o)
            vectors.append(v)
            colours += [(220, 40, 40, alpha), (40, 180, 40, alpha), (40, 80, 220, alpha)]
            radii += [radius] * 3
            labels += [f"{name} {axis}" for axis in "xyz"]
        if origins:
            rec.log(
                "world/pose",
                rr.Arrows3D(
                    origins=np.vstack(origins),
                    vectors=np.vstack(vectors),
                    radii=radii,
                    colors=colours,
                    labels=labels,
                    show_labels=False,
                ),
            )

    def _log_model_1d(
        self,
        maps: dict[str, Any],
        x_obs: NDArray[np.float64],
        y_obs: NDArray[np.float64],
        x_pending: NDArray[np.float64],
        chosen: NDArray[np.float64] | None,
    ) -> None:
        """Figs 5-6 on a canvas: quality panel on top, EI panel below, shared x axis."""
        mean, sd, ei = maps["mean"], maps["sd"], maps["ei"]
        u_ei = maps.get("unscented_ei")
        canvas = _Canvas1D.fit(
            float(min((mean - 2 * sd).min(), y_obs.min())),
            float(max((mean + 2 * sd).max(), y_obs.max())),
            float(ei.max() if u_ei is None else max(ei.max(), u_ei.max())),
        )
        self._log_curves_1d(maps, canvas, chosen)
        self._log_observations_1d(maps, canvas, x_obs, y_obs, x_pending)
        self._log_notice("model/notice", (PLOT_W / 2, -12.0), maps.get("degenerate"))
        self._log_ticks_1d(canvas)

    def _log_curves_1d(
        self, maps: dict[str, Any], canvas: _Canvas1D, chosen: NDArray[np.float64] | None
    ) -> None:
        """The +-2 sigma band, then mean, EI (UBO: their unscented kin) and the next trial."""
        mean, sd, ei = maps["mean"], maps["sd"], maps["ei"]
        x = PLOT_W * np.linspace(0.0, 1.0, len(mean))
        self._rec.log(
            "model/band",
            rr.LineStrips2D(
                np.stack(
                    [
                        np.column_stack([x, canvas.qy(mean - 2 * sd)]),
                        np.column_stack([x, canvas.qy(mean + 2 * sd)]),
                    ],
                    1,
                ),
                radii=PLOT_W / len(x),  # overlapping: the band reads as filled
                colors=[BAND],
                draw_order=1.0,
            ),
        )
        # Mean, EI and the next trial's line in one entity: a log call costs more than data.
        strips = [np.column_stack([x, canvas.qy(mean)]), np.column_stack([x, canvas.ey(ei)])]
        colours, labels = [RED, BLUE], ["mean", "EI"]
        u_mean, u_ei = maps.get("unscented_mean"), maps.get("unscented_ei")
        if u_mean is not None and u_ei is not None:
            # A UBO run: what it reports by and what its DIRECT maximised, on the same axes.
            strips += [
                np.column_stack([x, canvas.qy(u_mean)]),
                np.column_stack([x, canvas.ey(u_ei)]),
            ]
            colours += [ORANGE, CYAN]
            labels += ["unscented mean", "unscented EI"]
        widths = [1.2] * len(strips)
        if chosen is not None:
            at = PLOT_W * float(chosen[0])
            strips.append(np.array([[at, 0.0], [at, EI_TOP + EI_H]]))
            colours.append(NEXT_1D)
            labels.append("next")
            widths.append(0.8)
        self._rec.log(
            "model/curves",
            rr.LineStrips2D(
                strips,
                radii=widths,
                colors=colours,
                labels=labels,
                show_labels=False,
                draw_order=3.0,
            ),
        )

    def _log_observations_1d(
        self,
        maps: dict[str, Any],
        canvas: _Canvas1D,
        x_obs: NDArray[np.float64],
        y_obs: NDArray[np.float64],
        x_pending: NDArray[np.float64],
    ) -> None:
        """The observed trials on the quality panel, those in flight on its lower edge."""
        trials = list(maps.get("trials") or [None] * len(x_obs))
        labels = [
            f"{trial_name(t)}{self._where(np.array([u]))}, quality {v:.4g}"
            for t, u, v in zip(trials, x_obs, y_obs, strict=True)
        ]
        labels += [f"in flight{self._where(np.array([u]))}" for u in x_pending]
        positions = np.vstack(
            [
                np.column_stack([PLOT_W * x_obs, canvas.qy(y_obs)]),
                np.column_stack([PLOT_W * x_pending, np.full(len(x_pending), PLOT_H)]),
            ]
        )
        self._rec.log(
            "model/observations",
            rr.Points2D(
                positions,
                radii=[3.5] * len(x_obs) + [4.0] * len(x_pending),
                colors=[OBSERVED_1D] * len(x_obs) + [GREY] * len(x_pending),
                labels=labels,
                show_labels=False,
                draw_order=4.0,
            ),
        )

    def _log_ticks_1d(self, canvas: _Canvas1D) -> None:
        """Ticks of the parameter (mm or degrees), of the quality axis, which rescales with
        the data, and of EI's."""
        x_ticks = np.linspace(0.0, 1.0, 5)
        q_ticks = np.linspace(canvas.lo + canvas.pad, canvas.hi - canvas.pad, 4)
        p = self.space.parameters[0]
        tick_xy = [(PLOT_W * t, EI_TOP + EI_H + 14.0) for t in x_ticks]
        tick_xy += [(-34.0, float(canvas.qy(np.array([q]))[0])) for q in q_ticks]
        tick_xy += [(-34.0, EI_TOP), (-34.0, EI_TOP + EI_H)]
        labels = [tick_label(p.low + t * (p.high - p.low), p.unit) for t in x_ticks]
        labels += [f"{q:.3g}" for q in q_ticks]
        labels += [f"EI {canvas.ei_max:.2g}", "EI 0"]
        self._rec.log(
            "model/axes/ticks",
            rr.Points2D(tick_xy, radii=0.5, colors=[AXES], labels=labels, show_labels=True),
        )

    def _log_axes_1d(self) -> None:
        """The 1-D canvas's frames and axis title (static)."""
        p = self.space.parameters[0]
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
        self._rec.log(
            "model/axes/frames",
            rr.LineStrips2D(frames, radii=0.6, colors=[AXES]),
            static=True,
        )
        self._rec.log(
            "model/axes/title",
            rr.Points2D(
                [(PLOT_W / 2, EI_TOP + EI_H + 32.0)],
                radii=0.1,
                labels=[axis_title(p.name, p.unit)],
                show_labels=True,
            ),
            static=True,
        )

    def _log_model_2d(
        self,
        maps: dict[str, Any],
        X: NDArray[np.float64],
        P: NDArray[np.float64],
        chosen: NDArray[np.float64] | None,
    ) -> None:
        """Figs 7-9: heat maps (x: first parameter, y: second, growing upwards), each with
        its colour legend, and the trials on them."""
        n = int(maps["n"])
        for key, _, colormap in self._map_kinds():
            self._log_map(key, colormap, maps[key], n)
        self._log_map_points(maps, X, P, chosen, n)
        self._log_notice("model/points/notice", (n / 2, -4.0), maps.get("degenerate"))

    def _log_map(self, key: str, colormap: ColourMap, values: NDArray[np.float64], n: int) -> None:
        """One n x n heat map and the values its colour bar stands for at this trial."""
        image = values.reshape(n, n)[::-1].astype(np.float32)
        lo, hi = float(values.min()), float(values.max())
        if hi <= lo:
            hi = lo + 1e-12
        self._rec.log(
            f"model/{key}/map",
            rr.DepthImage(
                image,
                meter=1.0,
                colormap=colormap,
                depth_range=(lo, hi),
                magnification_filter="linear",
            ),
        )
        # The colour range follows the model, so the legend says what it is now.
        self._rec.log(
            f"model/{key}/legend/values",
            rr.Points2D(
                [(n + LEGEND_GAP + LEGEND_W + 3.5, y) for y in (0.5, n / 2, n - 0.5)],
                radii=0.05,
                labels=[legend_value(v, hi - lo) for v in (hi, (lo + hi) / 2, lo)],
                show_labels=True,
            ),
        )

    def _log_map_points(
        self,
        maps: dict[str, Any],
        X: NDArray[np.float64],
        P: NDArray[np.float64],
        chosen: NDArray[np.float64] | None,
        n: int,
    ) -> None:
        """One set of points (observed white, in flight grey, next red) in every map view;
        hover one for its trial, its parameters (all of them) and its quality. On a slice
        every trial is drawn projected onto it, the incumbent (on the slice) in yellow."""
        assert self._axes is not None
        i, j = self._axes
        d = self.space.dim
        U = np.vstack([X, P, np.zeros((0, d)) if chosen is None else chosen.reshape(1, d)])
        pixels = np.column_stack([U[:, i] * (n - 1) + 0.5, (1.0 - U[:, j]) * (n - 1) + 0.5])
        k = 0 if chosen is None else 1
        trials = list(maps.get("trials") or [None] * len(X))
        incumbent = maps["slice"]["incumbent"] if "slice" in maps else None
        on_slice = [incumbent is not None and t == incumbent for t in trials]
        labels = [
            f"{trial_name(t)}{', the incumbent (on the slice)' if at else ''}{self._where(u)}, "
            f"quality {v:.4g}"
            for t, at, u, v in zip(trials, on_slice, X, maps["y"], strict=True)
        ]
        labels += [f"in flight{self._where(u)}" for u in P]
        labels += [f"next trial{self._where(u)}" for u in U[len(X) + len(P) :]]
        radii = [0.9 if at else 0.6 for at in on_slice] + [0.6] * len(P) + [0.9] * k
        colours = [YELLOW if at else WHITE for at in on_slice] + [GREY] * len(P) + [RED] * k
        if any(on_slice):
            # The incumbent last, drawn on top: projected trials often pile up on it.
            order = [r for r in range(len(U)) if r != on_slice.index(True)]
            order.append(on_slice.index(True))
            pixels = pixels[order]
            labels = [labels[r] for r in order]
            radii = [radii[r] for r in order]
            colours = [colours[r] for r in order]
        self._rec.log(
            "model/points",
            rr.Points2D(
                pixels,
                radii=radii,
                colors=colours,
                labels=labels,
                show_labels=False,
                draw_order=10.0,
            ),
        )

    def _log_slice(self, cut: dict[str, Any], n: int) -> None:
        """Where a slice is: a label above the maps (the incumbent's trial and the values the
        other parameters are held at, in their units), and those values as AnyValues
        (``held_<name>``, physical units; ``incumbent_trial``) for readers of the file."""
        i, j = cut["axes"]
        params = self.space.from_unit(np.clip(np.asarray(cut["through"], dtype=float), 0, 1))
        held = [p for k, p in enumerate(self.space.parameters) if k not in (i, j)]
        trial = cut["incumbent"]
        who = (
            "the box centre (no trial complete yet)"
            if trial is None
            else f"the incumbent, trial {trial}"
        )
        # Two held values a line: a map view is narrow, and a 6-D run holds four.
        texts = [physical_text(p.name, params[p.name], p.unit) for p in held]
        where = ",\n".join(", ".join(texts[k : k + 2]) for k in range(0, len(texts), 2))
        values: dict[str, Any] = {f"held_{p.name}": params[p.name] for p in held}
        if trial is not None:
            values["incumbent_trial"] = trial
        self._rec.log(
            "model/slice",
            rr.Points2D(
                [(n / 2, SLICE_LABEL_Y)],
                radii=0.05,
                colors=[DARK],
                labels=[f"slice through {who}:\n{where}"],
                show_labels=True,
            ),
            rr.AnyValues(**values),
        )

    def _log_notice(self, entity: str, at: tuple[float, float], degenerate: str | None) -> None:
        """Say in the model's view that its fit is degenerate; clear it once it is not."""
        if degenerate:
            self._rec.log(
                entity,
                rr.Points2D(
                    [at],
                    radii=0.05,
                    colors=[RED],
                    labels=[f"degenerate model: {degenerate}"],
                    show_labels=True,
                ),
            )
        elif self._notice:
            self._rec.log(entity, rr.Clear(recursive=False))
        self._notice = bool(degenerate)

    def _where(self, unit: NDArray[np.float64]) -> str:
        """``: distance 12.3 mm, offset -4 mm``: a unit-cube point in the parameters' terms."""
        params = self.space.from_unit(np.clip(unit, 0.0, 1.0))
        return ": " + ", ".join(
            physical_text(p.name, params[p.name], p.unit) for p in self.space.parameters
        )

    def _log_map_legend(self, key: str, colormap: str) -> None:
        """A heat map's colour bar (static), in the colour map's own colours."""
        n = float(self.run.grid_2d)
        t = (np.arange(LEGEND_STEPS) + 0.5) / LEGEND_STEPS
        step = n / LEGEND_STEPS
        x0 = n + LEGEND_GAP
        # Boxes2D draws outlines only: the bands are short strips as thick as one step.
        bands = [
            [(x0, n - (i + 0.5) * step), (x0 + LEGEND_W, n - (i + 0.5) * step)]
            for i in range(LEGEND_STEPS)
        ]
        self._rec.log(
            f"model/{key}/legend/bar",
            rr.LineStrips2D(bands, radii=step / 2, colors=colormap_srgb(colormap, t)),
            static=True,
        )

    def _log_map_ticks(self, key: str, space: Any) -> None:
        """Axis ticks and titles of a heat map (static), in the parameters' units (mm for a
        length), and what the points mean (on a slice: every trial, projected onto it)."""
        assert self._axes is not None
        p, q = (space.parameters[k] for k in self._axes)
        n = float(self.run.grid_2d)
        ticks = np.linspace(0.0, 1.0, TICKS)
        positions = [(0.5 + t * (n - 1), n + 3.0) for t in ticks]
        labels = [tick_label(p.low + t * (p.high - p.low), p.unit) for t in ticks]
        positions += [(-6.0, 0.5 + (1 - t) * (n - 1)) for t in ticks]
        labels += [tick_label(q.low + t * (q.high - q.low), q.unit) for t in ticks]
        positions += [(n / 2, n + 7.0), (2.0, -3.0)]
        labels += [axis_title(p.name, p.unit), axis_title(q.name, q.unit)]
        self._rec.log(
            f"model/{key}/axes",
            rr.Points2D(positions, radii=0.05, labels=labels, show_labels=True),
            static=True,
        )
        # Labels take their point's colour: the key is one dark label, readable on the
        # label's light box.
        self._rec.log(
            f"model/{key}/axes/key",
            rr.Points2D(
                [(n / 2, n + 11.5)],
                radii=0.05,
                colors=[DARK],
                labels=[
                    "white: observed, grey: running, red: next"
                    if space.dim == 2
                    else "every trial, projected onto the slice\nwhite: observed, grey: running,"
                    "\nred: next, yellow: the incumbent"
                ],
                show_labels=True,
            ),
            static=True,
        )


@dataclass(frozen=True)
class _Canvas1D:
    """The 1-D canvas's scales: quality ``lo .. hi`` (padded by ``pad``) on the top panel,
    EI ``0 .. ei_max`` on the lower one (canvas y grows downwards)."""

    lo: float
    hi: float
    pad: float
    ei_max: float

    @classmethod
    def fit(cls, lo: float, hi: float, ei_max: float) -> _Canvas1D:
        pad = 0.05 * max(hi - lo, 1e-9)
        return cls(lo - pad, hi + pad, pad, ei_max)

    def qy(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        return PLOT_H * (self.hi - q) / (self.hi - self.lo)

    def ey(self, ei: NDArray[np.float64]) -> NDArray[np.float64]:
        scale = EI_H / self.ei_max if self.ei_max > 0 else 0.0
        return EI_TOP + EI_H - scale * ei


def rerun_binary() -> Path:
    """The viewer/CLI binary that rerun-sdk ships (the ``rerun`` script only forwards to it)."""
    import rerun_cli

    binary = Path(rerun_cli.__file__).with_name("rerun")
    return binary if binary.is_file() else Path(sys.executable).with_name("rerun")


def optimize_file(path: Path, timeout_s: float = 120.0) -> str | None:
    """Rewrite a finished recording with compacted chunks (``rerun rrd optimize``); None when
    done, else why not (the original is then left untouched).

    During a run the SDK's micro-batcher flushes every 0.2 s, so each entity gets a chunk per
    flush: hundreds of small chunks, which a viewer ingests one at a time (slowly, and showing
    a mixture of trials while they arrive). Compacted, each entity is a chunk or a few."""
    tmp = path.with_name(path.name + ".compacting")
    try:
        done = subprocess.run(
            [str(rerun_binary()), "rrd", "optimize", str(path), "-o", str(tmp)],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            check=False,
        )
        if done.returncode != 0 or not tmp.is_file() or tmp.stat().st_size == 0:
            lines = (done.stderr or done.stdout or "no output").strip().splitlines()
            return f"rerun rrd optimize exited {done.returncode}: {lines[-1] if lines else ''}"
        os.replace(tmp, path)
        return None
    except (OSError, subprocess.SubprocessError) as exc:
        return str(exc)
    finally:
        with contextlib.suppress(OSError):
            tmp.unlink()


def _shades(colour: tuple[int, int, int], n: int) -> list[tuple[int, int, int]]:
    """``n`` shades of one colour, darker to lighter (one per length scale)."""
    if n == 1:
        return [colour]
    return [
        tuple(int(c + (255 - c) * 0.6 * k / (n - 1)) for c in colour)  # type: ignore[misc]
        for k in range(n)
    ]


def _log10(value: float) -> float:
    """log10 of a positive finite value; NaN (a gap in the line) for 0, where EI underflowed."""
    return math.log10(value) if value > 0 and math.isfinite(value) else math.nan


def main() -> int:
    """The writer process: draw the entries read from stdin, in order, until it closes."""
    # Ctrl-C reaches the whole process group: the writer ends when the optimiser closes the
    # pipe, after the optimiser has written its last entries.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(message)s")
    stream = sys.stdin.buffer
    writer: RerunWriter | None = None
    failed = False
    try:
        while True:
            try:
                entry = pickle.load(stream)
            except (EOFError, pickle.UnpicklingError):
                break  # closed, or cut mid-entry by a killed optimiser
            if failed:
                continue  # keep reading so the optimiser never blocks on a full pipe
            try:
                writer = draw(writer, entry)
            except Exception:
                kind = type(entry.message).__name__ if isinstance(entry, Entry) else "?"
                log.exception("the Rerun recording failed at %s; the run goes on without it", kind)
                failed = True
    finally:
        if writer is not None and not writer.close():
            failed = True
    return 1 if failed else 0


def draw(writer: RerunWriter | None, entry: Entry) -> RerunWriter | None:
    """Draw one entry; a ``Start`` makes the writer (entries before it are dropped)."""
    message = entry.message
    if isinstance(message, Start):
        return RerunWriter(
            message.path, message.run, message.space, message.connect_url, message.assets
        )
    if writer is None:
        return None
    writer.at(entry.trial, entry.wall)
    match message:
        case Event(level=level, text=text):
            writer.event(level, text)
        case Completed(trial=trial, result=result, best=best, worker=worker):
            writer.completed(trial, result, best, worker)
        case Acquisition(max_ei=max_ei, xi=xi, hyperparameters=hyperparameters):
            writer.acquisition(max_ei, xi, hyperparameters)
        case Model(drawing=drawing):
            writer.model(drawing)
        case Grasp(grasp=grasp, force_closure=force_closure):
            writer.grasp(grasp, force_closure)
        case _:
            raise TypeError(f"not a recording message: {type(message).__name__}")
    return writer


if __name__ == "__main__":
    raise SystemExit(main())
