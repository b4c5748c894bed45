"""How a hand's fingers are driven when they close on a free object (``physics=dynamic``).

A finger is one motor on one joint (``joint``), closing at ``velocity`` (rad/s, or m/s for a
prismatic joint; ``direction`` says which sign of the joint closes) until its ``effort`` (N m
or N) cannot move it further: PyBullet's velocity motor with that force limit. ``coupled``
joints follow it through a gear (``q_c = ratio q + offset``: the BarrettHand's distal joint at
a third of the proximal plus a fixed bend, OpenRAVE's mimic). With ``breakaway`` the gear
lets go once the motor's joint stalls and the coupled joint closes alone at its own velocity
and effort (the BH8-280's TorqueSwitch). Joints the preshape sets and no finger drives (the
Barrett's spread) hold their value: the real joints are worm-driven and do not back-drive.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Coupling", "FingerDrive"]


@dataclass(frozen=True)
class Coupling:
    """A joint geared to a finger's motor joint: ``q_c = ratio q + offset``; after a
    breakaway it closes alone at ``velocity`` (same sign convention) with ``effort``, up to
    ``limit``."""

    joint: str
    ratio: float
    offset: float
    velocity: float
    effort: float
    limit: float


@dataclass(frozen=True)
class FingerDrive:
    finger: str  # the key of an outcome's finger_stops
    joint: str
    direction: float  # +1: the joint's value grows as the finger closes; -1: it shrinks
    velocity: float  # closing speed, > 0
    effort: float  # the motor's torque (N m) or force (N) limit
    limit: float  # the joint's value fully closed
    coupled: Coupling | None = None
    breakaway: bool = False
