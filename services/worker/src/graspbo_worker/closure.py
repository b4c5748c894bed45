"""Closing a finger until it touches, as every hand does it (conservative advancement).

A hand (:mod:`graspbo_worker.hands`) closes each of its fingers along one parameter ``q`` (a
joint angle in radians, or a jaw's travel in metres) until one of the links it moves touches
the object (or, for a hand whose fingers can meet, another link of the hand), or ``q``
reaches its limit. How the joints move with ``q`` is the hand's: OpenRAVE's BarrettHand
closes its proximal joint with the distal rigidly coupled, the parallel-jaw gripper slides a
jaw.

"Touches" means the link's closest distance to the obstacle reaches ``TARGET_GAP_M`` (within
``GAP_TOLERANCE_M``), found by conservative advancement: no point of a link moves faster
than ``v`` metres per unit of ``q`` (the hand gives ``v``: a link's farthest point from a
joint's axis summed over the joints that move it, or 1 for a translation), so advancing
by ``s = (d - TARGET_GAP_M) / v`` cannot pass through the object. Secant steps (capped at
``SECANT_CAP`` CA steps) speed up the approach, and an overshoot is bracketed and solved by
false position (Illinois). Hitting the target gap precisely, rather than stepping by a fixed
amount, makes the contact set a continuous function of the grasp parameters, so the quality
landscape has no stepping noise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from graspbo_common.grasping import DEFAULT_TOUCH_M

__all__ = [
    "DEFAULT_RADII",
    "GAP_TOLERANCE_M",
    "PENETRATION_M",
    "QUERY_RADIUS_M",
    "TARGET_GAP_M",
    "TOUCH_M",
    "QueryRadii",
    "first_contact",
]

TARGET_GAP_M = 1e-4
GAP_TOLERANCE_M = 2e-5
TOUCH_M = DEFAULT_TOUCH_M  # a link at most this far from the object at the end is a contact
PENETRATION_M = 1e-4  # a start pose overlapping more than this is a collision
QUERY_RADIUS_M = 0.016  # closest-point queries look at most this far
MIN_QUERY_RADIUS_M = 0.001
RADIUS_GROWTH = 3.0  # an empty query costs little; a thick shell of answers costs much
SECANT_CAP = 3.0
MAX_STEPS = 60


@dataclass(frozen=True)
class QueryRadii:
    """How a closest-point query on an obstacle chooses its radius (:mod:`probes`): at least
    ``min_m`` (a guess of the distance, grown a little), at most ``max_m``, times ``growth``
    after a miss. A mesh answers with every triangle within the radius, so the radius is what
    a query costs; any radius at or above the distance gives the same, exact distance."""

    max_m: float = QUERY_RADIUS_M
    min_m: float = MIN_QUERY_RADIUS_M
    growth: float = RADIUS_GROWTH


DEFAULT_RADII = QueryRadii()


SafeAngle = Callable[[float], tuple[float, float, bool]]


def first_contact(safe_angle: SafeAngle, q0: float, q_max: float) -> tuple[float, bool]:
    """Smallest ``q`` in ``[q0, q_max]`` where a link touches, or ``(q_max, False)``.

    ``safe_angle(q) -> (s, err, exact)``: ``s`` = min over the moving links of
    ``(d - TARGET_GAP_M) / v`` (a safe step, in units of ``q``), ``err`` =
    ``d - TARGET_GAP_M`` of that link (m), ``exact`` = False when nothing was within the
    query radius (``s`` is then only a lower bound). Touching = ``|err| <= GAP_TOLERANCE_M``.
    """
    q = q0
    s, err, exact = safe_angle(q)
    if err <= GAP_TOLERANCE_M:  # touching (or overlapping) from the start
        return q, True
    prev: tuple[float, float] | None = None
    for _ in range(MAX_STEPS):
        if q >= q_max:
            return q_max, False
        step = s
        if prev is not None and exact and prev[1] > s:
            secant = s * (q - prev[0]) / (prev[1] - s)
            step = max(step, min(secant, SECANT_CAP * s))
        q_new = min(q + step, q_max)
        s_new, err_new, exact_new = safe_angle(q_new)
        if abs(err_new) <= GAP_TOLERANCE_M:
            return q_new, True
        if err_new < 0:
            return _bracket(safe_angle, (q, s), (q_new, s_new))
        prev = (q, s) if exact else None
        q, s, err, exact = q_new, s_new, err_new, exact_new
    return q, False


def _bracket(
    safe_angle: SafeAngle, lo: tuple[float, float], hi: tuple[float, float]
) -> tuple[float, bool]:
    """Illinois false position on ``s`` between ``lo`` (s > 0) and ``hi`` (s < 0)."""
    (a, sa), (b, sb) = lo, hi
    side = 0
    for _ in range(40):
        m = b - sb * (b - a) / (sb - sa)
        m = min(max(m, a + 1e-9), b - 1e-9)
        sm, err, _ = safe_angle(m)
        if abs(err) <= GAP_TOLERANCE_M:
            return m, True
        if err > 0:
            a, sa = m, sm
            if side == 1:
                sb /= 2
            side = 1
        else:
            b, sb = m, sm
            if side == -1:
                sa /= 2
            side = -1
        if b - a < 1e-7:
            break
    return a, True
