"""``graspbo show``: a picture of a grasp without a display or a browser.

``graspbo show RUN --png FILE`` draws a run's reported grasp (``--trial N``: that trial);
``graspbo show --object mug --set distance_m=0.02 --png FILE`` draws one grasp. The grasp is
closed again, noise-free, by the worker's own simulator with the run's settings (object, hand,
physics, closure, procedure), so the picture is the grasp the run scored. Matplotlib (Agg, no
display) draws the object's mesh, the hand's URDF primitives where the links came to rest, the
contacts and their inward normals, in two views, with the parameters (mm, degrees), the
quality and force closure in the caption.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.cli_types import int_in
from graspbo_common.errors import GraspboError
from graspbo_common.protocol import ObjectiveSpec
from numpy.typing import NDArray

__all__ = ["register"]

Array = NDArray[np.float64]
VIEWS = ((22.0, -60.0), (88.0, -90.0))  # (elevation, azimuth): oblique, and from above


class ShowError(GraspboError, ValueError):
    """The run or the trial to show cannot be found."""


def register(sub: Any) -> None:
    p = sub.add_parser("show", help="a PNG of a grasp: a run's reported one, or --object --set")
    p.add_argument("run", nargs="?", type=Path, default=None, metavar="RUN",
                   help="runs/<run-id> (omit to show one grasp of --object)")  # fmt: skip
    p.add_argument("--trial", type=int_in(0, 10**6), default=None,
                   help="that trial of RUN (0-based; default: the reported grasp)")  # fmt: skip
    p.add_argument("--png", type=Path, required=True, help="where to write the picture")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a grasp parameter, without RUN (repeatable)")  # fmt: skip
    p.add_argument("--catalogue", action="store_true",
                   help="the paper's seven objects (its Fig. 3), not a grasp")  # fmt: skip
    p.add_argument("--object", default=None, help="without RUN: the object (default mug)")
    p.add_argument("--hand", default="barrett", help="without RUN: the hand (default barrett)")
    p.add_argument("--physics", default=None, help="without RUN: dynamic (default) | kinematic")
    p.set_defaults(handler=cmd_show)


def cmd_show(args: argparse.Namespace) -> int:
    from graspbo_common.writable import check_writable_file

    check_writable_file(args.png, "--png")
    if args.catalogue:
        draw_catalogue(args.png)
        print(f"the paper's seven objects -> {args.png}")
        return 0
    if args.run is not None:
        spec, params, label, run_dir = _from_run(args.run, args.trial)
    else:
        from graspbo_worker.cli import parse_sets

        if not args.set:
            raise ShowError("show needs RUN, or --object and at least one --set NAME=VALUE")
        spec, params, label, run_dir = _from_options(args), parse_sets(args.set, "show"), "", None
    evaluation, drawing = _close(spec, params, run_dir)
    caption = _caption(spec, params, evaluation, label)
    _draw(drawing, evaluation.grasp, caption, args.png)
    print(f"{caption.splitlines()[0]} -> {args.png}")
    return 0


def _from_options(args: argparse.Namespace) -> ObjectiveSpec:
    from graspbo_common.grasping import DEFAULT_PHYSICS, check_physics

    physics = args.physics or DEFAULT_PHYSICS
    check_physics(physics)
    return ObjectiveSpec("grasp", object=args.object or "mug", hand=args.hand, physics=physics)


def _from_run(
    run_dir: Path, trial: int | None
) -> tuple[ObjectiveSpec, dict[str, float], str, Path]:
    """The run's objective (noise-free) and the parameters of the trial to show."""
    import msgspec
    from graspbo_optimizer.journal import JournalError, read_journal

    try:
        records = read_journal(run_dir / "trials.jsonl")
    except (JournalError, OSError) as exc:
        raise ShowError(f"{run_dir} is not a run folder: {exc}") from None
    settings = records[0]["settings"]
    objective = msgspec.convert(settings["objective"], ObjectiveSpec)
    if objective.name != "grasp":
        raise ShowError(f"run {run_dir} optimises {objective.name}, not a grasp: nothing to draw")
    issued = {r["trial"]: r["params"] for r in records if r.get("event") == "issued"}
    if trial is None:
        trial, why = _reported_trial(run_dir, records)
    else:
        why = f"trial {trial}"
    if trial not in issued:
        raise ShowError(f"run {run_dir} has no trial {trial} (it has 0 to {len(issued) - 1})")
    spec = msgspec.structs.replace(objective, noise=None)
    return spec, issued[trial], why, run_dir


def _reported_trial(run_dir: Path, records: list[dict[str, Any]]) -> tuple[int, str]:
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
        chosen = summary.get("incumbent") or summary.get("best")
        return int(chosen["trial"]), f"trial {chosen['trial']}, the run's reported grasp"
    except (OSError, ValueError, KeyError, TypeError):
        pass
    done = [r for r in records if r.get("event") == "completed"]
    if not done:
        raise ShowError(f"run {run_dir} has no completed trial to show")
    best = max(done, key=lambda r: r["value"])
    return int(best["trial"]), f"trial {best['trial']}, the best observed"


def _close(
    spec: ObjectiveSpec, params: dict[str, float], run_dir: Path | None
) -> tuple[Any, tuple[Array, Any, Any]]:
    """Close the grasp with the worker's evaluator; the object's mesh and the hand's
    primitives to draw it with."""
    from graspbo_optimizer import grasp_scene
    from graspbo_worker.evaluator import TrialEvaluator

    evaluator = TrialEvaluator()
    if spec.object_sha256 is not None and run_dir is not None:
        from graspbo_optimizer.object_asset import load_object_asset

        evaluator.meshes.fetch = lambda sha: load_object_asset(run_dir, sha)
    try:
        obj, sim = evaluator._grasp_target(spec)
        evaluation = evaluator.evaluate_grasp(spec, params, None)
        assets = Path(sim.assets_dir)
        manifest = json.loads((assets / "manifest.json").read_text())
        if isinstance(obj, str):
            mesh = assets / manifest["objects"][obj]["mesh"]
            vertices, faces = grasp_scene.parse_obj(mesh.read_text())
        else:
            vertices, faces = np.asarray(obj.vertices), np.asarray(obj.faces)
        urdf = manifest.get("hands", {"barrett": manifest.get("hand")})[spec.hand]
        hand = grasp_scene.hand_primitives((assets / urdf).read_text())
    finally:
        evaluator.close()
    return evaluation, (vertices, faces, hand)


def _caption(spec: ObjectiveSpec, params: dict[str, float], evaluation: Any, label: str) -> str:
    shown = ", ".join(
        f"{k} = {v * 1000:.1f} mm" if k.endswith("_m") else
        f"{k} = {math.degrees(v):.1f}°" if k.endswith("_rad") else f"{k} = {v:g}"
        for k, v in params.items()
    )  # fmt: skip
    fc = "force closure" if evaluation.diagnostics.get("force_closure") else "no force closure"
    head = f"{spec.object} ({spec.hand}, {spec.physics}): quality {evaluation.value:.4f}, {fc}"
    return f"{head}\n{shown}" + (f"\n{label}" if label else "")


def _draw(drawing: tuple[Array, Any, Any], grasp: Any, caption: str, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vertices, faces, hand = drawing
    fig = plt.figure(figsize=(10, 5.4))
    for k, (elev, azim) in enumerate(VIEWS):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        _draw_scene(ax, vertices, faces, hand, grasp)
        ax.view_init(elev=elev, azim=azim)
        ax.set_title(("oblique" if k == 0 else "from above"), fontsize=9)
        if k == 1:  # seen end-on, the vertical axis's ticks are a smudge
            ax.set_zticks([])
            ax.set_zlabel("")
    fig.suptitle(caption, fontsize=9)
    _save(fig, png, dpi=120)


def _save(fig: Any, png: Path, dpi: int) -> None:
    """Write the figure (one line if it cannot be) and free it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    try:
        fig.savefig(png, dpi=dpi)
    except OSError as exc:
        raise ShowError(f"--png {png}: cannot be written ({exc.strerror or exc})") from None
    finally:
        plt.close(fig)


def _draw_scene(ax: Any, vertices: Array, faces: Any, hand: Any, grasp: Any) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # type: ignore[import-untyped]

    ax.add_collection3d(
        Poly3DCollection(
            vertices[faces], facecolors=(0.75, 0.75, 0.8, 0.6), edgecolor="none", shade=True
        )
    )
    points = [vertices]
    if grasp is not None and grasp.link_poses:
        for triangles, colour in _hand_triangles(hand, grasp.link_poses):
            ax.add_collection3d(
                Poly3DCollection(triangles, facecolors=colour, edgecolor="none", shade=True)
            )
            points.append(triangles.reshape(-1, 3))
    if grasp is not None and grasp.contact_points:
        size = float(np.linalg.norm(vertices, axis=1).max())
        p = np.asarray(grasp.contact_points, dtype=float).reshape(-1, 3)
        n = np.asarray(grasp.contact_normals, dtype=float).reshape(-1, 3) * 0.35 * size
        ax.scatter(p[:, 0], p[:, 1], p[:, 2], color="crimson", s=14, depthshade=False)
        ax.quiver(p[:, 0], p[:, 1], p[:, 2], n[:, 0], n[:, 1], n[:, 2], color="crimson",
                  linewidth=1.0)  # fmt: skip
    every = np.concatenate(points)
    lo, hi = every.min(axis=0), every.max(axis=0)
    centre, half = (lo + hi) / 2, float((hi - lo).max()) / 2
    for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        set_lim(c - half, c + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.set_zlabel("z (m)", fontsize=7)
    ax.tick_params(labelsize=6)


def draw_catalogue(png: Path) -> None:
    """The paper's seven objects (its Fig. 3), each in its own frame, one scale for all."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from graspbo_common.objects import OBJECT_NAMES
    from graspbo_optimizer import grasp_scene
    from graspbo_worker.assets_build import default_assets_dir
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    assets = default_assets_dir()
    manifest = json.loads((assets / "manifest.json").read_text())
    meshes = {
        name: grasp_scene.parse_obj((assets / manifest["objects"][name]["mesh"]).read_text())
        for name in OBJECT_NAMES
    }
    half = max(float(np.abs(v).max()) for v, _ in meshes.values())
    fig = plt.figure(figsize=(12, 6))
    for k, (name, (vertices, faces)) in enumerate(meshes.items()):
        ax = fig.add_subplot(2, 4, k + 1, projection="3d")
        ax.add_collection3d(
            Poly3DCollection(
                vertices[faces], facecolors=(0.6, 0.65, 0.8, 1.0), edgecolor="none", shade=True
            )
        )
        for set_lim in (ax.set_xlim, ax.set_ylim, ax.set_zlim):
            set_lim(-half, half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=20.0, azim=-60.0)
        ax.set_title(name.replace("_", " "), fontsize=9)
        ax.tick_params(labelsize=5)
    fig.suptitle("The paper's seven objects (Fig. 3), object frames, one scale (m)", fontsize=10)
    _save(fig, png, dpi=110)


def _hand_triangles(hand: Any, link_poses: dict[str, list[float]]) -> list[tuple[Array, Any]]:
    """Each placed URDF primitive as triangles (object frame) and its colour."""
    import trimesh
    from graspbo_optimizer import grasp_scene

    out = []
    for shape in ("box", "capsule", "cylinder"):
        placed = grasp_scene.place_primitives(hand, link_poses, shape)
        for k in range(len(placed.links)):
            size = placed.sizes[k]
            if shape == "box":
                mesh = trimesh.creation.box(extents=size)
            elif shape == "capsule":
                mesh = trimesh.creation.capsule(height=size[1], radius=size[0], count=[8, 8])
            else:
                mesh = trimesh.creation.cylinder(radius=size[0], height=size[1], sections=12)
            R = grasp_scene.quaternion_to_matrix(placed.quaternions[k : k + 1])[0]
            v = np.asarray(mesh.vertices) @ R.T + placed.centres[k]
            out.append((v[np.asarray(mesh.faces)], tuple(placed.colors[k] / 255.0)))
    return out
