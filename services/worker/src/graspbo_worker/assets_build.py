"""``graspbo assets``: build the hands' URDFs and the object meshes, deterministically.

Everything comes from two specs: the hands' models (:mod:`graspbo_worker.hands`) and the
object catalogue (:mod:`graspbo_common.objects`). Each mesh is built in its base frame
(trimesh primitives, revolved profiles, an extruded star; manifold3d for the mug's handle),
moved so that its centre of mass (uniform density) is the origin, rounded to 1 µm and written
as OBJ with fixed formatting, so regenerating gives byte-identical files.

Layout::

    assets/hand/barrett_like.urdf  OpenRAVE's BarrettHand (graspbo_worker.hands.barrett)
    assets/hand/parallel_jaw.urdf  the parallel-jaw gripper (graspbo_worker.hands.parallel)
    assets/objects/<name>.obj
    assets/decompositions/<sha256>.parts.obj
                                   a concave object's convex parts, for the dynamic closing
                                   (graspbo_worker.decomposition), by its mesh's hash
    assets/manifest.json           hands (name -> URDF); centre of mass (base frame), ρ,
                                   bounds, volume per object

ρ = max_v |v - c| over the mesh vertices v (c = centre of mass): GraspIt!'s "maxRadius",
the torque scale of the wrench space.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from graspbo_common.objects import (
    OBJECTS,
    Cuboid,
    Cylinder,
    Mug,
    ObjectSpec,
    Sphere,
    StarPrism,
    WineGlass,
)
from numpy.typing import NDArray

from graspbo_worker.decomposition import DECOMPOSITIONS_DIR, convex_parts, parts_text
from graspbo_worker.hands import MODELS

__all__ = ["build_all", "build_mesh", "default_assets_dir", "obj_text"]

# Tessellation: the contact normals are interpolated (graspbo_worker.normals), so the
# facets only need to keep the surface within ~0.1 mm of the true shape.
ICOSPHERE_SUBDIVISIONS = 4
REVOLVE_SECTIONS = 32
TORUS_SECTIONS = (36, 12)

MANIFEST = "manifest.json"


def default_assets_dir() -> Path:
    """``$GRASPBO_ASSETS`` if set, else the repository's ``assets/`` (found upwards)."""
    import os

    env = os.environ.get("GRASPBO_ASSETS")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "assets").is_dir() and (parent / "pyproject.toml").is_file():
            return parent / "assets"
    return Path.cwd() / "assets"


def _revolve(profile: NDArray[np.float64]) -> Any:
    import trimesh

    # trimesh revolves an open (r, z) line that starts and ends on the axis.
    return trimesh.creation.revolve(profile, sections=REVOLVE_SECTIONS)


def _star_prism(spec: StarPrism) -> Any:
    """Extrusion of the star: a fan from the centre for the caps, quads for the sides."""
    import trimesh

    xy = spec.outline()
    n = len(xy)
    bottom = np.column_stack([xy, np.zeros(n)])
    top = np.column_stack([xy, np.full(n, spec.height_m)])
    centres = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, spec.height_m]])
    vertices = np.vstack([bottom, top, centres])
    cb, ct = 2 * n, 2 * n + 1
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(cb, j, i), (ct, n + i, n + j), (i, j, n + j), (i, n + j, n + i)]
    return trimesh.Trimesh(vertices, np.array(faces), process=False)


def _mug(spec: Mug) -> Any:
    import trimesh

    cup = _revolve(spec.profile())
    handle = trimesh.creation.torus(
        spec.handle_radius_m,
        spec.handle_tube_m,
        major_sections=TORUS_SECTIONS[0],
        minor_sections=TORUS_SECTIONS[1],
    )
    # Torus axis z -> horizontal, perpendicular to the handle's direction.
    handle.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
    handle.apply_transform(trimesh.transformations.rotation_matrix(spec.handle_yaw_rad, [0, 0, 1]))
    handle.apply_translation(spec.handle_direction() * spec.outer_radius_m)
    handle.apply_translation([0.0, 0.0, spec.height_m / 2])
    # Cut the handle just inside the outer wall so its ends are buried in the wall.
    inner = trimesh.creation.cylinder(
        radius=spec.outer_radius_m - spec.wall_m / 2, height=4 * spec.height_m, sections=64
    )
    inner.apply_translation([0.0, 0.0, spec.height_m / 2])
    handle = handle.difference(inner, engine="manifold")
    return trimesh.boolean.union([cup, handle], engine="manifold")


def build_mesh(spec: ObjectSpec) -> Any:
    """The object's watertight mesh in its base frame (before centring)."""
    import trimesh

    if isinstance(spec, Sphere):
        return trimesh.creation.icosphere(subdivisions=ICOSPHERE_SUBDIVISIONS, radius=spec.radius_m)
    if isinstance(spec, Cylinder):
        mesh = trimesh.creation.cylinder(
            radius=spec.radius_m, height=spec.height_m, sections=REVOLVE_SECTIONS
        )
        mesh.apply_translation([0.0, 0.0, spec.height_m / 2])
        return mesh
    if isinstance(spec, Cuboid):
        mesh = trimesh.creation.box(extents=spec.size_m)
        mesh.apply_transform(trimesh.transformations.rotation_matrix(spec.yaw_rad, [0, 0, 1]))
        return mesh
    if isinstance(spec, WineGlass):
        return _revolve(spec.profile())
    if isinstance(spec, Mug):
        return _mug(spec)
    if isinstance(spec, StarPrism):
        return _star_prism(spec)
    raise TypeError(f"no mesh builder for {type(spec).__name__}")


def obj_text(vertices: NDArray[np.float64], faces: NDArray[np.int64], comment: str) -> str:
    """Wavefront OBJ with 6-decimal vertices (1 µm) and 1-based faces."""
    lines = [f"# {comment}", f"# {len(vertices)} vertices, {len(faces)} faces"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    return "\n".join(lines) + "\n"


def _centred(spec: ObjectSpec) -> tuple[Any, NDArray[np.float64]]:
    """The mesh moved to its centre of mass and rounded to 1 µm, still watertight."""
    import trimesh

    mesh = build_mesh(spec)
    com = np.asarray(mesh.center_mass, dtype=float)
    vertices = np.round(np.asarray(mesh.vertices) - com, 6) + 0.0  # + 0.0 drops -0.0
    # Rounding can merge vertices of the boolean's slivers: weld them, drop flat triangles.
    centred = trimesh.Trimesh(vertices, np.asarray(mesh.faces), process=True)
    centred.update_faces(centred.nondegenerate_faces())
    centred.remove_unreferenced_vertices()
    if not (centred.is_watertight and centred.is_winding_consistent):
        raise RuntimeError(f"mesh of {spec.name} is not watertight after rounding")
    return centred, com


def build_all(out_dir: Path | None = None) -> dict[str, Any]:
    """Write the URDF, the meshes and the manifest under ``out_dir``; return the manifest."""
    out_dir = Path(out_dir) if out_dir is not None else default_assets_dir()
    (out_dir / "hand").mkdir(parents=True, exist_ok=True)
    (out_dir / "objects").mkdir(parents=True, exist_ok=True)
    hands = {}
    for name, model in MODELS.items():
        (out_dir / "hand" / model.urdf_name).write_text(model.urdf())
        hands[name] = f"hand/{model.urdf_name}"
    objects: dict[str, Any] = {}
    for name, spec in OBJECTS.items():
        mesh, com = _centred(spec)
        vertices = np.asarray(mesh.vertices)
        text = obj_text(vertices, np.asarray(mesh.faces), f"graspbo object {name} ({spec.kind})")
        path = out_dir / "objects" / f"{name}.obj"
        path.write_text(text)
        digest = hashlib.sha256(text.encode()).hexdigest()
        concave = spec.kind in ("mug", "wine_glass", "star_prism")
        if concave:
            parts = convex_parts(vertices, np.asarray(mesh.faces))
            (out_dir / DECOMPOSITIONS_DIR).mkdir(exist_ok=True)
            (out_dir / DECOMPOSITIONS_DIR / f"{digest}.parts.obj").write_text(parts_text(parts))
        objects[name] = {
            "kind": spec.kind,
            "mesh": f"objects/{name}.obj",
            "sha256": digest,
            "vertices": len(vertices),
            "faces": len(mesh.faces),
            "watertight": bool(mesh.is_watertight),
            "concave": concave,
            "volume_m3": round(float(mesh.volume), 12),
            "centre_of_mass_base_m": [round(float(c), 9) for c in com],
            "rho_m": round(float(np.linalg.norm(vertices, axis=1).max()), 9),
            "bounds_m": {
                "low": [round(float(x), 6) for x in vertices.min(axis=0)],
                "high": [round(float(x), 6) for x in vertices.max(axis=0)],
            },
        }
    # "hand": the default hand's URDF, as manifests before the hands map named it.
    manifest = {"hand": hands["barrett"], "hands": hands, "objects": objects}
    (out_dir / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return manifest
