"""``--object-file``, ``--object-scale`` and ``--object-frame``: every command that grasps."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from graspbo_common.cli_types import FloatRange
from graspbo_common.hands import DEFAULT_HAND

# From nanometres to metres and back: a scale outside is a typo (or 1e300).
OBJECT_SCALE = FloatRange(0.0, 1e9, low_open=True)

__all__ = ["add_object_file_arguments", "load_object_file"]


def add_object_file_arguments(group: Any) -> None:
    group.add_argument(
        "--object-file",
        type=Path,
        default=None,
        metavar="PATH",
        help="grasp this mesh instead of --object: OBJ, STL, PLY or a one-link URDF",
    )
    group.add_argument(
        "--object-scale",
        type=OBJECT_SCALE,
        default=1.0,
        metavar="S",
        help=OBJECT_SCALE.help(
            "multiplies the file's numbers to give metres (0.001 for millimetres; default 1)"
        ),
    )
    group.add_argument(
        "--object-frame",
        choices=("mass", "centroid", "file"),
        default="mass",
        help="the object's origin: its centre of mass (default), surface centroid, or the file's",
    )


def load_object_file(args: argparse.Namespace) -> Any:
    """The checked mesh of ``--object-file`` (a :class:`LoadedMesh`; its warnings printed
    once on stderr), or None when the command grasps a catalogue object."""
    if args.object_file is None:
        return None
    from graspbo_common.mesh_object import load_mesh_file

    loaded = load_mesh_file(
        args.object_file,
        scale=args.object_scale,
        frame=args.object_frame,
        hand=args.hand or DEFAULT_HAND,
    )
    for warning in loaded.warnings:
        print(f"graspbo: warning: {args.object_file}: {warning}", file=sys.stderr)
    return loaded
