"""Kinematic finger closure like OpenRAVE's grasper (plugins/grasper/grasperplanner.cpp).

Each finger, one after the other, closes its proximal joint ``q`` with the distal joint
rigidly coupled (``q / 3 + 0.8727``, :func:`graspbo_worker.hand.coupled_distal`) until any
of its links touches the object or another link of the hand, or ``q`` reaches its limit
(``rigid``, OpenRAVE's behaviour and the default). ``breakaway`` models the real BH8-280's
TorqueSwitch instead: once the proximal link is stopped (or at its limit), the distal joint
keeps closing alone until it touches or reaches its own limit.

"Touches" means the link's closest distance to the obstacle reaches ``TARGET_GAP_M`` (within
``GAP_TOLERANCE_M``), found by conservative advancement: no point of a link moves faster
than ``v`` metres per radian of its joint (``v`` = its farthest point from the axis, summed
over the joints that move it), so closing by ``s = (d - TARGET_GAP_M) / v`` cannot pass
through the object (nor the hand: its other links stand still while one finger closes).
Secant steps (capped at ``SECANT_CAP`` CA steps) speed up the approach, and an overshoot
is bracketed and solved by false position (Illinois). Hitting the target gap precisely,
rather than stepping by a fixed angle, makes the contact set a continuous function of the
grasp parameters, so the quality landscape has no stepping noise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from graspbo_common.grasping import DEFAULT_TOUCH_M

from graspbo_worker import hand

__all__ = [
    "GAP_TOLERANCE_M",
    "PENETRATION_M",
    "QUERY_RADIUS_M",
    "TARGET_GAP_M",
    "TOUCH_M",
    "FingerSpeeds",
    "coupled_distal",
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
class FingerSpeeds:
    """Largest speed (m/rad) of a point of each link per radian of the moving joint."""

    proximal_coupled: float
    distal_coupled: float
    distal_alone: float

    @classmethod
    def of_hand(cls) -> FingerSpeeds:
        lp = hand.PROXIMAL_LENGTH_M + hand.PROXIMAL_RADIUS_M
        ld = hand.DISTAL_LENGTH_M
        return cls(
            proximal_coupled=lp,
            distal_coupled=hand.PROXIMAL_LENGTH_M + ld + hand.DISTAL_COUPLING * ld,
            distal_alone=ld,
        )


SafeAngle = Callable[[float], tuple[float, float, bool]]


def first_contact(safe_angle: SafeAngle, q0: float, q_max: float) -> tuple[float, bool]:
    """Smallest ``q`` in ``[q0, q_max]`` where a link touches, or ``(q_max, False)``.

    ``safe_angle(q) -> (s, err, exact)``: ``s`` = min over the moving links of
    ``(d - TARGET_GAP_M) / v`` (rad, a safe step), ``err`` = ``d - TARGET_GAP_M`` of that
    link (m), ``exact`` = False when nothing was within the query radius (``s`` is then
    only a lower bound). Touching = ``|err| <= GAP_TOLERANCE_M``.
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


def coupled_distal(q: float) -> float:
    return min(hand.coupled_distal(q), hand.DISTAL_RANGE_RAD[1])


PROXIMAL_MAX = hand.PROXIMAL_RANGE_RAD[1]
DISTAL_MAX = hand.DISTAL_RANGE_RAD[1]
