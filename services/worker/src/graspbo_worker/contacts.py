"""From the engine's touching points to the grasp's contact set (pure NumPy).

OpenRAVE's grasper keeps every collision contact of every hand link with the target (palm
and knuckles included) and rates at most 16 of them. A triangle mesh answers a closest-point
query with one point per nearby triangle, so one touching link gives several points, some
of them the same place seen from two triangles sharing an edge. Hence:

1. merge: points within ``MERGE_RADIUS_M`` of an already kept point are the same contact
   (points are visited nearest-first, so the kept one is the link's closest);
2. subsample: at most ``MAX_CONTACTS`` by farthest-point sampling from the nearest point,
   which keeps the set's extent (what the wrench space's torques depend on) and is
   deterministic.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["MAX_CONTACTS", "MERGE_RADIUS_M", "PATCH_TOLERANCE_M", "select_contacts"]

MAX_CONTACTS = 16  # OpenRAVE's grasper
MERGE_RADIUS_M = 1e-3
# A sample of a link's flat gripping surface (a hand's contact segments) is part of the
# link's contact when it is this close to the object as the link's nearest point: the
# extent of a face or line contact. A curved surface then stays one contact: on the sphere
# (r = 30 mm) the samples within 10 µm lie within 0.8 mm of the nearest point, inside
# MERGE_RADIUS_M.
PATCH_TOLERANCE_M = 1e-5


def select_contacts(
    points: NDArray[np.float64],
    gaps: NDArray[np.float64],
    merge_radius_m: float = MERGE_RADIUS_M,
    max_contacts: int = MAX_CONTACTS,
) -> NDArray[np.intp]:
    """Indices of the kept contacts among ``points`` (k, 3) with hand-object ``gaps`` (k,),
    in the order they were picked (the nearest first)."""
    order = np.argsort(gaps, kind="stable")
    kept: list[int] = []
    for i in order:
        if kept and np.min(np.linalg.norm(points[kept] - points[i], axis=1)) < merge_radius_m:
            continue
        kept.append(int(i))
    if len(kept) <= max_contacts:
        return np.asarray(kept, dtype=np.intp)
    candidates = points[kept]
    chosen = [0]
    far = np.linalg.norm(candidates - candidates[0], axis=1)
    while len(chosen) < max_contacts:
        nxt = int(np.argmax(far))
        chosen.append(nxt)
        far = np.minimum(far, np.linalg.norm(candidates - candidates[nxt], axis=1))
    return np.asarray([kept[c] for c in chosen], dtype=np.intp)
