"""A concave object as convex parts, so that it can move as a free rigid body.

Bullet collides a moving body only through convex shapes (a triangle mesh collides only when
static), so the dynamic closing (:mod:`graspbo_worker.dynamics`) moves a concave mesh as a
compound of convex hulls: CoACD's collision-aware approximate convex decomposition (Wei et
al., SIGGRAPH 2022; the ``coacd`` package), which cuts the mesh where its concavity exceeds
``THRESHOLD`` and keeps each part's hull. The hulls hold the mesh (each is the hull of a part
of it), so a hand resting on them is never inside the mesh; where they bridge a concavity
they stand proud of it by at most about the threshold times the mesh's size. The contacts
are measured on the mesh itself (:mod:`graspbo_worker.simulator`), not on the hulls.

A decomposition costs seconds (the mug: ~13 s), so it is made once per mesh and kept by the
mesh's SHA-256: in memory, in the read-only ``assets/decompositions`` folder (``graspbo
assets`` writes the built-in objects'), then in a cache folder the worker was given. The
file is text: ``o part<k>`` then the part's hull vertices as ``v x y z`` lines (metres, 9
significant digits), so the same mesh gives the same bytes on every machine (CoACD is run
with a fixed seed).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from graspbo_common.errors import GraspboError
from graspbo_common.writable import write_atomically
from numpy.typing import NDArray

__all__ = [
    "DECOMPOSITIONS_DIR",
    "THRESHOLD",
    "ConvexParts",
    "DecompositionError",
    "convex_parts",
    "parts_text",
    "read_parts",
]

log = logging.getLogger("graspbo.worker")

# CoACD's concavity threshold. 0.02 keeps the parts' volume within 1 % of the mesh's on the
# mug and the star prism and within 9 % on the wine glass (inside its bowl); its default,
# 0.05, fills 9 % of the mug and 33 % of the glass.
THRESHOLD = 0.02
SEED = 0
DECOMPOSITIONS_DIR = "decompositions"

Parts = list[NDArray[np.float64]]


class DecompositionError(GraspboError, ValueError):
    """A mesh that cannot be cut into convex parts, or a parts file that is not one."""


def parts_text(parts: Parts) -> str:
    lines = []
    for k, part in enumerate(parts):
        lines.append(f"o part{k}")
        lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in part]
    return "\n".join(lines) + "\n"


def read_parts(text: str, source: str) -> Parts:
    """The parts of a file :func:`parts_text` wrote (DecompositionError when it is not one)."""
    parts: Parts = []
    current: list[list[float]] | None = None
    for number, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if fields and fields[0] == "o":
            current = []
            parts.append(current)  # type: ignore[arg-type]
            continue
        try:
            if current is not None and fields[0] == "v" and len(fields) == 4:
                current.append([float(x) for x in fields[1:]])
                continue
        except (ValueError, IndexError):
            pass
        raise DecompositionError(f"convex parts file {source}, line {number} is not 'o' or 'v'")
    out = [np.asarray(p, dtype=float).reshape(-1, 3) for p in parts]
    if not out or any(len(p) < 4 or not np.all(np.isfinite(p)) for p in out):
        raise DecompositionError(f"convex parts file {source} has a part of < 4 finite points")
    return out


def _decompose(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> Parts:
    import coacd

    coacd.set_log_level("error")
    try:
        found = coacd.run_coacd(
            coacd.Mesh(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int64)),
            threshold=THRESHOLD,
            seed=SEED,
        )
    except Exception as exc:  # CoACD raises its own (RuntimeError) on a mesh it cannot cut
        raise DecompositionError(f"the mesh cannot be cut into convex parts ({exc})") from None
    # Round as the file does, so a part read back from disk is the part first used.
    return [np.array([[float(f"{x:.9g}") for x in v] for v in part]) for part, _ in found]


class ConvexParts:
    """Decompositions by mesh hash: memory, then ``assets/decompositions``, then a cache
    folder (written there when made; a folder that cannot be written costs a warning)."""

    def __init__(self, assets_dir: Path, cache_dir: Path | None = None) -> None:
        self.assets_dir = assets_dir / DECOMPOSITIONS_DIR
        self.cache_dir = cache_dir
        self._known: dict[str, Parts] = {}

    def get(self, sha256: str, vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> Parts:
        known = self._known.get(sha256)
        if known is not None:
            return known
        name = f"{sha256}.parts.obj"
        for folder in (self.assets_dir, self.cache_dir):
            if folder is None or not (folder / name).is_file():
                continue
            try:
                parts = read_parts((folder / name).read_text(), str(folder / name))
            except (OSError, UnicodeDecodeError, DecompositionError) as exc:
                log.warning("ignoring convex parts file %s (%s)", folder / name, exc)
                continue
            self._known[sha256] = parts
            return parts
        parts = _decompose(vertices, faces)
        self._known[sha256] = parts
        if self.cache_dir is not None:
            why = None
            try:
                self.cache_dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                why = exc.strerror or str(exc)
            why = why or write_atomically(self.cache_dir / name, parts_text(parts).encode())
            if why is not None:
                log.warning("cannot keep convex parts in %s (%s)", self.cache_dir, why)
        return parts


def convex_parts(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> Parts:
    """CoACD's decomposition of a mesh, rounded as it is kept on disk."""
    return _decompose(vertices, faces)
