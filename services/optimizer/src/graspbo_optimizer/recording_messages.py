"""What the recorder sends its writer process: one frozen dataclass per kind of entry.

The recorder (:mod:`.recording`, in the optimiser's process) pickles an :class:`Entry` per
thing to draw down a pipe; the writer (:mod:`.rerun_writer`) matches on the message's type.
Plain values and arrays only: unpickling must not import the optimiser or Zenoh.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from graspbo_common.protocol import GraspData, TrialResult
    from graspbo_common.space import ParameterSpace

__all__ = [
    "Acquisition",
    "Completed",
    "Entry",
    "Event",
    "Grasp",
    "Message",
    "Model",
    "RunInfo",
    "Start",
]


@dataclass(frozen=True)
class RunInfo:
    """What the writer needs to know about the run."""

    run_id: str
    object: str | None  # the grasped object; None when the objective is not a grasp
    object_mesh: Path | None  # a user's mesh (the run folder's asset); None: the catalogue's
    stop_ei: float  # the EI stop rule's bar (standardised), drawn beside max EI
    ard: bool  # one length scale per parameter (named in the hyperparameter plot)
    grid_2d: int  # cells per axis of the 2-D model maps
    unscented: bool  # a UBO run: its unscented mean and EI are drawn too
    # d > 2: the two parameters (indices, x then y) whose slice the maps are drawn on
    slice_axes: tuple[int, int] | None = None
    hand: str = "barrett"  # the hand the grasps close (drawn from its URDF in the assets)


@dataclass(frozen=True)
class Start:
    path: Path
    run: RunInfo
    space: ParameterSpace
    connect_url: str | None
    assets: Path


@dataclass(frozen=True)
class Event:
    level: str  # "INFO", "WARN", "ERROR"
    text: str


@dataclass(frozen=True)
class Completed:
    trial: int
    result: TrialResult
    best: float | None  # best observed quality once this trial is in
    worker: str  # the worker's short name


@dataclass(frozen=True)
class Acquisition:
    max_ei: float
    xi: float
    hyperparameters: dict[str, Any]


@dataclass(frozen=True)
class Model:
    drawing: dict[str, Any]  # grid maps and points (:meth:`RerunRecorder._drawing`)


@dataclass(frozen=True)
class Grasp:
    grasp: GraspData
    force_closure: bool


Message = Start | Event | Completed | Acquisition | Model | Grasp


@dataclass(frozen=True)
class Entry:
    """A message with its times: ``trial`` None keeps the writer's last trial."""

    message: Message
    wall: float
    trial: int | None
