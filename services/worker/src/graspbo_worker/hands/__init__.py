"""The hands the worker can close, by name: one module each, one line here.

``MODELS[name]`` is the worker's model of the hand ``name`` of :data:`graspbo_common.hands.HANDS`
(:class:`graspbo_worker.hands.base.HandModel`). A third hand is a new module with its model
and a line below (and its :class:`~graspbo_common.hands.HandSpec` in graspbo_common.hands,
which the optimiser reads to size its grasp space).
"""

from __future__ import annotations

from graspbo_common.hands import get_hand

from graspbo_worker.hands import barrett, parallel
from graspbo_worker.hands.base import Closing, HandModel, LinkGeometry

__all__ = ["MODELS", "Closing", "HandModel", "LinkGeometry", "hand_model"]

MODELS: dict[str, HandModel] = {
    "barrett": barrett.MODEL,
    "parallel": parallel.MODEL,
}


def hand_model(name: str) -> HandModel:
    """The worker's model of a hand (UnknownHandError, one line, for a bad name)."""
    get_hand(name)  # the error lists the hands the optimiser knows
    return MODELS[name]
