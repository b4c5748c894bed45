"""The recording's default layout (a Rerun blueprint): what a reader sees on opening it.

Left, the grasp in the object frame over the event log; right, the time series over the
model: the 1-D canvas (:mod:`.rerun_writer` draws it in these units), the 2-D maps, or with
more than two parameters the same maps on a slice through the incumbent.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal

import rerun.blueprint as rrb
from rerun.blueprint.encodings import TextLogColumn, TimelineColumn

if TYPE_CHECKING:
    from graspbo_common.space import ParameterSpace

    from graspbo_optimizer.recording_messages import RunInfo

__all__ = [
    "EI_H",
    "EI_TOP",
    "PLOT_H",
    "PLOT_W",
    "SLICE_LABEL_Y",
    "ColourMap",
    "blueprint",
    "map_kinds",
]

ColourMap = Literal["viridis", "magma", "plasma"]

# 1-D model canvas (Spatial2DView units; y grows downwards as in an image).
PLOT_W = 600.0
PLOT_H = 300.0
EI_TOP = 340.0
EI_H = 110.0

# 2-D maps (grid cells): a slice's label sits above the map, this high.
SLICE_LABEL_Y = -12.0
SLICE_TOP = -17.0


def map_kinds(unscented: bool) -> list[tuple[str, str, ColourMap]]:
    """The 2-D heat maps (entity, view title, colour map): a UBO run adds what it reports by
    and what its DIRECT maximises."""
    kinds: list[tuple[str, str, ColourMap]] = [
        ("mean", "GP mean", "viridis"),
        ("sd", "GP σ", "magma"),
        ("ei", "EI", "plasma"),
    ]
    if unscented:
        kinds += [
            ("unscented_mean", "unscented mean", "viridis"),
            ("unscented_ei", "unscented EI", "plasma"),
        ]
    return kinds


def blueprint(run: RunInfo, space: ParameterSpace) -> rrb.Blueprint:
    model = _model_view(run, space.dim)
    series = _series_views()
    right = rrb.Vertical(series, model, row_shares=[2, 3]) if model is not None else series
    left = rrb.Vertical(_scene_view(), _events_view(), row_shares=[3, 1])
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[4, 5]),
        rrb.TimePanel(timeline="trial", state="collapsed"),
        collapse_panels=True,
    )


def _scene_view() -> rrb.Spatial3DView:
    return rrb.Spatial3DView(
        name="grasp (object frame)",
        origin="world",
        eye_controls=rrb.EyeControls3D(
            position=(0.06, -0.26, 0.14), look_target=(-0.03, 0.0, 0.0), eye_up=(0.0, 0.0, 1.0)
        ),
    )


def _events_view() -> rrb.TextLogView:
    # Every line is /events and completions name their trial: the body gets the width.
    return rrb.TextLogView(
        name="events",
        origin="events",
        columns=rrb.TextLogColumns(
            timeline_columns=[TimelineColumn("trial", visible=False)],
            text_log_columns=[
                TextLogColumn("EntityPath", visible=False),
                TextLogColumn("LogLevel"),
                TextLogColumn("Body"),
            ],
        ),
    )


def _series_views() -> rrb.Vertical:
    # Legends in the corner the data leave free most often: quality climbs to the right,
    # EI falls to the right, the variances sit apart from the length scales.
    return rrb.Vertical(
        rrb.TimeSeriesView(
            name="quality",
            origin="metrics",
            contents=["metrics/quality", "metrics/quality_noise_free", "metrics/best_so_far"],
            plot_legend=rrb.PlotLegend(corner="RightBottom"),
        ),
        rrb.Tabs(
            rrb.TimeSeriesView(
                name="acquisition (log10)",
                origin="metrics/acquisition",
                plot_legend=rrb.PlotLegend(corner="LeftBottom"),
            ),
            rrb.TimeSeriesView(
                name="hyperparameters (log10)",
                origin="metrics/hyperparameters",
                plot_legend=rrb.PlotLegend(corner="RightTop"),
            ),
            rrb.TimeSeriesView(
                name="evaluation time (s)",
                origin="metrics/evaluation_s",
                plot_legend=rrb.PlotLegend(corner="RightTop"),
            ),
        ),
    )


def _model_view(run: RunInfo, dim: int) -> Any:
    """The 1-D canvas, the 2-D maps side by side (UBO's five on a grid), or the same maps
    on a slice for d > 2 (titled so; room above them for where the slice is)."""
    if dim == 1:
        return rrb.Spatial2DView(
            name="GP: mean ±2σ (red), EI (blue)",
            origin="model",
            visual_bounds=rrb.VisualBounds2D(
                x_range=(-60.0, PLOT_W + 30.0), y_range=(-20.0, EI_TOP + EI_H + 60.0)
            ),
        )
    sliced = dim > 2 and run.slice_axes is not None
    if dim != 2 and not sliced:
        return None
    grid = float(run.grid_2d)
    shared = ["$origin/**", "/model/points/**", *(["/model/slice"] if sliced else [])]
    views = [
        rrb.Spatial2DView(
            name=f"{title}, slice" if sliced else title,
            origin=f"model/{key}",
            contents=shared,
            # The map, its ticks, colour bar and key (and where a slice is), and no more.
            visual_bounds=rrb.VisualBounds2D(
                x_range=(-9.0, grid + 10.0),
                y_range=(SLICE_TOP if sliced else -5.0, grid + 14.0),
            ),
        )
        for key, title, _ in map_kinds(run.unscented)
    ]
    return rrb.Horizontal(*views) if len(views) <= 3 else rrb.Grid(*views, grid_columns=3)
