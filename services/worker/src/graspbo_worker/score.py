"""What a grasp trial reports to the optimiser (:data:`graspbo_common.grasping.SCORES`).

    quality           Q, the wrench-space quality (the paper's)
    held              1 when the lift-and-shake test held the object, else 0
    quality_if_held   Q when held, else min(Q, 0) - (2 TOUCH_BOUND + 1)

Every touching grasp has Q >= -TOUCH_BOUND (:mod:`graspbo_worker.quality`), so a held grasp
scores at least -TOUCH_BOUND and one that was dropped at most -(3 TOUCH_BOUND + 1): below
every held grasp, and still ordered by how near it came to force closure.
"""

from __future__ import annotations

from graspbo_worker.quality import TOUCH_BOUND

__all__ = ["NOT_HELD_SHIFT", "scored"]

NOT_HELD_SHIFT = 2 * TOUCH_BOUND + 1


def scored(score: str, quality: float, held: bool | None) -> float:
    if score == "quality":
        return quality
    if held is None:
        raise ValueError(f"score {score!r} needs the lift-and-shake test's outcome")
    if score == "held":
        return 1.0 if held else 0.0
    return quality if held else min(quality, 0.0) - NOT_HELD_SHIFT
