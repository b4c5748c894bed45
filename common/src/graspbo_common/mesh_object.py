"""A user's object from a mesh file, and the content-addressed asset both services speak.

The optimiser loads the user's file once (OBJ, STL, PLY, or a URDF with one link), checks
it, scales it to metres and moves it to the object frame; what it then sends to workers is
the *canonical asset*: that mesh as a small OBJ text (vertices in metres in the object frame,
triangles), addressed by its SHA-256. A worker on another host fetches the bytes once by hash
(``graspbo/v1/asset/<sha256>``), checks the hash and parses them with
:func:`mesh_from_asset`: it never sees the user's file, its units or its frame.

Object frame, as for the built-in objects (:mod:`graspbo_common.objects`): +z up as in the
file (a mesh lies as its file has it), origin at

- ``mass`` (default): the centre of mass of the solid (uniform density), which is where the
  wrench-space quality takes its torques; a mesh that is not watertight has no inside, so its
  convex hull's centre of mass stands in (with a warning);
- ``centroid``: the area-weighted centroid of the surface;
- ``file``: the file's own origin.

ρ (the torque scale of the quality) is the largest distance from the origin to a vertex,
the same for the hull (the farthest point of a hull is one of the mesh's vertices).
Collision uses the mesh as it is (concavity kept), as for the built-in objects.

Imports trimesh on first use: the object catalogue and the optimiser's grasp spaces import
without it.
"""

from __future__ import annotations

import hashlib
import io
import math
import stat
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from graspbo_common.errors import GraspboError
from graspbo_common.hands import DEFAULT_HAND, get_hand

__all__ = [
    "FRAMES",
    "MAX_ASSET_BYTES",
    "MAX_FILE_BYTES",
    "MAX_TRIANGLES",
    "MAX_VERTICES",
    "MESH_SUFFIXES",
    "MIN_SIZE_M",
    "LoadedMesh",
    "MeshFileError",
    "MeshObject",
    "asset_sha256",
    "load_mesh_file",
    "mesh_from_asset",
    "object_name",
]

# What a worker fetches and keeps, and what an optimiser reads from the user's disk: a 20 000
# triangle mesh is about 1 MB as the canonical OBJ; 16 MiB is about 300 000 triangles.
MAX_ASSET_BYTES = 16 * 2**20
MAX_FILE_BYTES = 64 * 2**20
# PyBullet's limits of one mesh shape: 524288 indices (3 a triangle) and 131072 vertices (a
# file's mesh beyond them: "createCollisionShape failed").
MAX_TRIANGLES = 524288 // 3
MAX_VERTICES = 131072
# Beyond this, in any unit, a file's number is no coordinate (and its square overflows the
# geometry's arithmetic long before 1e300).
MAX_COORDINATE = 1e12
# A mesh whose thinnest spread (singular value) is below this share of its widest is flat.
FLAT_RATIO = 1e-9
# An object smaller than this in every direction is not graspable by a hand: the file is in
# other units (metres read as kilometres, or a scale applied twice).
MIN_SIZE_M = 0.005
# No object a hand grasps is this long: a side beyond it is a stray vertex or wrong units.
MAX_SIZE_M = 100.0
MESH_SUFFIXES = (".obj", ".stl", ".ply")
FRAMES = ("mass", "centroid", "file")
Frame = Literal["mass", "centroid", "file"]

Vertices = NDArray[np.float64]
Faces = NDArray[np.int64]


class MeshFileError(GraspboError, ValueError):
    """A mesh file or a mesh asset that cannot be an object (one line: what and why)."""


@dataclass(frozen=True)
class MeshObject:
    """A user's object: the canonical mesh (metres, object frame) and its content address.

    Plays the part of a catalogue spec (``base_com``, ``base_bounds``) wherever the grasp
    space is derived, so a mesh's space is derived as a built-in object's."""

    name: str
    sha256: str
    vertices: Vertices = field(repr=False)
    faces: Faces = field(repr=False)
    watertight: bool
    kind: Literal["mesh"] = "mesh"
    # Every trial validates its grasp against the object's space, which reads the bounds:
    # over a 10 000-vertex mesh that costs ~0.8 ms a trial when computed each time.
    _bounds: tuple[Vertices, Vertices] = field(init=False, repr=False, compare=False)
    _rho_m: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        bounds = (self.vertices.min(axis=0), self.vertices.max(axis=0))
        object.__setattr__(self, "_bounds", bounds)
        object.__setattr__(self, "_rho_m", float(np.linalg.norm(self.vertices, axis=1).max()))

    def base_com(self) -> NDArray[np.float64]:
        return np.zeros(3)

    def base_bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        lo, hi = self._bounds
        return lo.copy(), hi.copy()  # a caller's change must not move the object

    @property
    def rho_m(self) -> float:
        return self._rho_m


def object_name(obj: str | MeshObject) -> str:
    """What an outcome calls the object: a catalogue name, or the user's mesh's name."""
    return obj if isinstance(obj, str) else obj.name


@dataclass(frozen=True)
class LoadedMesh:
    """What :func:`load_mesh_file` made of a file: the object, its asset bytes, and what the
    user should know (a hull standing in, degenerate triangles dropped)."""

    mesh: MeshObject
    asset: bytes
    warnings: tuple[str, ...]
    source: str

    def describe(self) -> dict[str, Any]:
        lo, hi = self.mesh.base_bounds()
        return {
            "name": self.mesh.name,
            "kind": "mesh",
            "source": self.source,
            "sha256": self.mesh.sha256,
            "asset_bytes": len(self.asset),
            "vertices": len(self.mesh.vertices),
            "faces": len(self.mesh.faces),
            "watertight": self.mesh.watertight,
            "rho_m": round(self.mesh.rho_m, 6),
            "bounds_m": {"low": lo.round(6).tolist(), "high": hi.round(6).tolist()},
            "size_m": (hi - lo).round(6).tolist(),
            "warnings": list(self.warnings),
        }


def asset_sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _canonical_obj(vertices: Vertices, faces: Faces) -> bytes:
    # Nine significant digits (well under a micrometre on a metre-sized object) keep the text
    # small; the worker's mesh is the parsed text, so both sides use the same numbers.
    lines = ["# graspbo mesh asset: metres, object frame"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices.tolist()]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces.tolist()]
    return ("\n".join(lines) + "\n").encode()


def _parse_canonical(data: bytes, what: str) -> tuple[Vertices, Faces]:
    vertices: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []
    try:
        for line in data.decode("ascii").splitlines():
            fields = line.split()
            if not fields or fields[0] == "#":
                continue
            if fields[0] == "v" and len(fields) == 4:
                vertices.append((float(fields[1]), float(fields[2]), float(fields[3])))
            elif fields[0] == "f" and len(fields) == 4:
                faces.append((int(fields[1]) - 1, int(fields[2]) - 1, int(fields[3]) - 1))
            else:
                raise ValueError(f"line {line[:40]!r}")
    except (UnicodeDecodeError, ValueError) as exc:
        raise MeshFileError(f"{what} is not a graspbo mesh asset ({exc})") from None
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(f) < 4 or f.min() < 0 or f.max() >= len(v) or not np.isfinite(v).all():
        raise MeshFileError(
            f"{what} is not a graspbo mesh asset ({len(v)} vertices, {len(f)} triangles, "
            "indices or coordinates out of range)"
        )
    return v, f


def mesh_from_asset(
    data: bytes, name: str, sha256: str | None = None, what: str | None = None
) -> MeshObject:
    """The object a canonical asset describes; ``sha256``, when given, must be its hash."""
    what = what or f"mesh asset of {name!r}"
    if len(data) > MAX_ASSET_BYTES:
        raise MeshFileError(
            f"{what} is {len(data) / 2**20:.1f} MiB: the limit is {MAX_ASSET_BYTES // 2**20} MiB"
        )
    digest = asset_sha256(data)
    if sha256 is not None and digest != sha256:
        raise MeshFileError(
            f"{what} does not match its hash: expected sha256 {sha256[:12]}…, got {digest[:12]}…"
        )
    vertices, faces = _parse_canonical(data, what)
    import trimesh

    watertight = bool(trimesh.Trimesh(vertices, faces, process=False).is_watertight)
    return MeshObject(name, digest, vertices, faces, watertight)


def _read_trimesh(path: Path, file_type: str) -> Any:
    import trimesh

    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MeshFileError(f"mesh file {path} cannot be read ({exc.strerror or exc})") from None
    _check_triangle_count(path, _counted_faces(data, file_type))
    if file_type == "obj":
        # Only its numbers matter; trimesh would guess another encoding with a module it
        # does not install, and blame the file for a comment in Latin-1.
        data = data.decode("utf-8", errors="replace").encode("utf-8")
    try:
        # Unprocessed: trimesh's processing drops non-finite vertices with their faces.
        mesh = trimesh.load(io.BytesIO(data), file_type=file_type, force="mesh", process=False)
    except Exception as exc:  # trimesh's loaders raise anything from a broken file
        raise MeshFileError(
            f"mesh file {path} is not a valid {file_type.upper()} mesh ({type(exc).__name__}: "
            f"{str(exc)[:80]})"
        ) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshFileError(
            f"mesh file {path} holds no triangles: expected a triangle mesh in "
            f"{file_type.upper()} format"
        )
    _check_finite(path, np.asarray(mesh.vertices, dtype=float))
    mesh.process()
    return mesh


def _counted_faces(data: bytes, file_type: str) -> int:
    """The faces a mesh file declares, counted without parsing it (0 if it does not say)."""
    if file_type == "stl":
        if len(data) >= 84:
            declared = int.from_bytes(data[80:84], "little")
            if len(data) == 84 + 50 * declared:  # binary STL: 50 bytes a triangle
                return declared
        return data.count(b"endfacet")
    if file_type == "obj":
        return data.count(b"\nf ") + data.startswith(b"f ")
    if file_type == "ply":
        header = data[: data.find(b"end_header")] if b"end_header" in data else b""
        for line in header.splitlines():
            words = line.split()
            if words[:2] == [b"element", b"face"] and len(words) == 3 and words[2].isdigit():
                return int(words[2])
    return 0


def _check_triangle_count(path: Path, triangles: int) -> None:
    if triangles > MAX_TRIANGLES:
        raise MeshFileError(
            f"mesh file {path} has {triangles} triangles: the limit is {MAX_TRIANGLES} (PyBullet "
            "takes at most 3 x 174762 indices for a mesh); simplify it, e.g. with a quadric "
            "decimation"
        )


def _check_finite(path: Path, vertices: NDArray[np.float64]) -> None:
    bad = np.flatnonzero(~(np.abs(vertices) <= MAX_COORDINATE).all(axis=1))
    if bad.size:
        raise MeshFileError(
            f"mesh file {path} has {bad.size} vertices with a coordinate that is not a number "
            f"of at most {MAX_COORDINATE:g} in size (the first: vertex {int(bad[0]) + 1}, "
            f"{vertices[bad[0]].tolist()})"
        )


def _check_size(path: Path) -> None:
    try:
        status = path.stat()
    except FileNotFoundError:
        raise MeshFileError(f"mesh file {path} does not exist") from None
    except OSError as exc:
        raise MeshFileError(f"mesh file {path} cannot be read ({exc.strerror or exc})") from None
    if not stat.S_ISREG(status.st_mode):
        # A device or a pipe has no size to check (/dev/zero says 0, and never ends).
        what = "a directory" if stat.S_ISDIR(status.st_mode) else "not a regular file"
        raise MeshFileError(
            f"mesh file {path} is {what}: expected a file ({', '.join(MESH_SUFFIXES)} or .urdf)"
        )
    size = status.st_size
    if size > MAX_FILE_BYTES:
        raise MeshFileError(
            f"mesh file {path} is {size / 2**20:.0f} MiB: the limit is "
            f"{MAX_FILE_BYTES // 2**20} MiB (simplify it, e.g. with a quadric decimation)"
        )
    if size == 0:
        raise MeshFileError(f"mesh file {path} is empty")


def _rpy_matrix(rpy: tuple[float, float, float]) -> NDArray[np.float64]:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y),
                              math.sin(y))  # fmt: skip
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _floats(text: str | None, n: int, default: float) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    values = tuple(float(x) for x in text.split())
    if len(values) == 1 and n == 3:
        values = values * 3
    if len(values) != n:
        raise ValueError(f"{text!r} is not {n} numbers")
    return values


def _urdf_mesh(path: Path) -> Any:
    """The one link's collision geometry (its visual if it has none), placed by its origin."""
    import trimesh

    try:
        root = ET.fromstring(path.read_bytes())
    except (OSError, ET.ParseError) as exc:
        raise MeshFileError(f"URDF {path} cannot be read as XML ({exc})") from None
    links = root.findall("link")
    if len(links) != 1:
        raise MeshFileError(
            f"URDF {path} has {len(links)} links: expected one (the object), as a URDF object is"
        )
    elements = links[0].findall("collision") or links[0].findall("visual")
    parts = []
    try:
        for element in elements:
            origin = element.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, 3, 0.0)
            r, p, y = _floats(origin.get("rpy") if origin is not None else None, 3, 0.0)
            part = _urdf_geometry(path, element.find("geometry"))
            transform = np.eye(4)
            transform[:3, :3], transform[:3, 3] = _rpy_matrix((r, p, y)), xyz
            parts.append(part.apply_transform(transform))
    except ValueError as exc:
        raise MeshFileError(f"URDF {path}: {exc}") from None
    if not parts:
        raise MeshFileError(f"URDF {path}: its link has no collision or visual geometry")
    return trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]


def _urdf_geometry(urdf: Path, geometry: ET.Element | None) -> Any:
    import trimesh

    shape = None if geometry is None else next(iter(geometry), None)
    if shape is None:
        raise ValueError("a geometry element without a shape")
    if shape.tag == "mesh":
        filename = shape.get("filename", "")
        if "://" in filename:
            raise ValueError(
                f"mesh {filename!r}: only a path relative to the URDF (or absolute) is supported"
            )
        mesh_path = (urdf.parent / filename).resolve()
        if mesh_path.suffix.lower() not in MESH_SUFFIXES:
            raise ValueError(f"mesh {filename!r}: expected {', '.join(MESH_SUFFIXES)}")
        _check_size(mesh_path)
        mesh = _read_trimesh(mesh_path, mesh_path.suffix.lower()[1:])
        return mesh.apply_scale(_floats(shape.get("scale"), 3, 1.0))
    if shape.tag == "box":
        return trimesh.creation.box(extents=_floats(shape.get("size"), 3, 0.0))
    if shape.tag == "sphere":
        return trimesh.creation.icosphere(subdivisions=3, radius=float(shape.get("radius", "0")))
    if shape.tag == "cylinder":
        radius, length = float(shape.get("radius", "0")), float(shape.get("length", "0"))
        return trimesh.creation.cylinder(radius=radius, height=length, sections=48)
    raise ValueError(f"geometry {shape.tag!r}: expected mesh, box, sphere or cylinder")


def _source_mesh(path: Path) -> Any:
    _check_size(path)
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        return _urdf_mesh(path)
    if suffix not in MESH_SUFFIXES:
        raise MeshFileError(
            f"mesh file {path}: unknown format {suffix or '(no suffix)'!r}: expected "
            f"{', '.join(MESH_SUFFIXES)} or .urdf"
        )
    return _read_trimesh(path, suffix[1:])


def _origin(mesh: Any, frame: Frame, warnings: list[str]) -> NDArray[np.float64]:
    if frame == "file":
        return np.zeros(3)
    if frame == "centroid":
        return np.asarray(mesh.centroid, dtype=float)
    if mesh.is_watertight and mesh.volume > 0:
        return np.asarray(mesh.center_mass, dtype=float)
    warnings.append(
        "the mesh is not watertight: its convex hull stands in for the centre of mass "
        "(collision keeps the mesh as it is)"
    )
    return np.asarray(mesh.convex_hull.center_mass, dtype=float)


def _check_extent(path: Path, size: NDArray[np.float64], hand: str) -> None:
    spec = get_hand(hand)
    across = 2 * spec.reach_m
    shown = " × ".join(f"{s:.3g}" for s in size)
    if size.min() > across:
        raise MeshFileError(
            f"mesh file {path} is {shown} m after scaling: no side fits the {spec.name} hand "
            f"(its fingers reach {spec.reach_m} m in front of the palm, so it closes on "
            f"nothing wider than about {across:.2g} m); wrong units? --object-scale 0.001 "
            "reads millimetres"
        )
    if size.max() > MAX_SIZE_M:
        raise MeshFileError(
            f"mesh file {path} is {shown} m after scaling: larger than {MAX_SIZE_M:g} m in some "
            "direction; a stray vertex, or wrong units? (--object-scale multiplies the file's "
            "numbers)"
        )
    if size.max() < MIN_SIZE_M:
        raise MeshFileError(
            f"mesh file {path} is {shown} m after scaling: smaller than {MIN_SIZE_M} m in "
            "every direction; wrong units? (--object-scale multiplies the file's numbers)"
        )


def _clean(mesh: Any, path: Path, warnings: list[str]) -> Any:
    vertices = np.asarray(mesh.vertices, dtype=float)
    _check_finite(path, vertices)
    if len(vertices) > MAX_VERTICES or len(mesh.faces) > MAX_TRIANGLES:
        raise MeshFileError(
            f"mesh file {path} has {len(mesh.faces)} triangles on {len(vertices)} vertices: the "
            f"limits are {MAX_TRIANGLES} and {MAX_VERTICES} (PyBullet's); simplify it, e.g. with "
            "a quadric decimation"
        )
    keep = mesh.nondegenerate_faces(height=1e-12)
    dropped = int((~keep).sum())
    if dropped:
        mesh.update_faces(keep)
        mesh.remove_unreferenced_vertices()
        warnings.append(f"{dropped} degenerate triangles (no area) dropped")
    if len(mesh.faces) < 4:
        raise MeshFileError(
            f"mesh file {path} has {len(mesh.faces)} triangles with an area: expected a "
            "surface (at least 4)"
        )
    return mesh


def _check_solid(path: Path, vertices: NDArray[np.float64]) -> None:
    """A flat (or straight) mesh has no inside, no volume and no centre of mass a hand could
    close on: its vertices must span three dimensions."""
    centred = vertices - vertices.mean(axis=0)
    spans = np.linalg.svd(centred, compute_uv=False) if len(vertices) >= 3 else np.zeros(1)
    spans = np.pad(spans, (0, 3 - spans.size))
    if spans[2] <= FLAT_RATIO * max(spans[0], 1e-300):
        raise MeshFileError(
            f"mesh file {path} is flat: all its vertices lie in one plane (or on one line); "
            "expected a solid object (give a plate its thickness)"
        )


def load_mesh_file(
    path: Path,
    scale: float = 1.0,
    frame: Frame = "mass",
    hand: str = DEFAULT_HAND,
    name: str | None = None,
) -> LoadedMesh:
    """Load, check and canonicalise a user's mesh file; :class:`MeshFileError` if it cannot
    be an object (missing, empty, corrupt, too large, degenerate, in the wrong units)."""
    path = Path(path)
    if not (math.isfinite(scale) and scale > 0):
        raise MeshFileError(f"--object-scale {scale!r}: expected a positive number")
    if frame not in FRAMES:
        raise MeshFileError(f"--object-frame {frame!r}: expected one of {', '.join(FRAMES)}")
    warnings: list[str] = []
    mesh = _clean(_source_mesh(path), path, warnings)
    mesh.apply_scale(scale)
    _check_extent(path, np.asarray(mesh.extents, dtype=float), hand)
    _check_solid(path, np.asarray(mesh.vertices, dtype=float))
    mesh.apply_translation(-_origin(mesh, frame, warnings))
    asset = _canonical_obj(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces))
    if len(asset) > MAX_ASSET_BYTES:
        raise MeshFileError(
            f"mesh file {path} has {len(mesh.faces)} triangles ({len(asset) / 2**20:.0f} MiB as "
            f"an asset): the limit is {MAX_ASSET_BYTES // 2**20} MiB (simplify it)"
        )
    label = name or _name_of(path)
    return LoadedMesh(mesh_from_asset(asset, label), asset, tuple(warnings), str(path))


def _name_of(path: Path) -> str:
    """The file's stem as an id (letters, digits, '_', '.', '-'; at most 40 characters)."""
    stem = "".join(c if c.isalnum() or c in "_.-" else "_" for c in path.stem).strip("._")
    return (stem or "mesh")[:40]
