"""The one base class of every error graspbo reports to a user as a one-line message."""

from __future__ import annotations

__all__ = ["GraspboError"]


class GraspboError(Exception):
    """An error whose message says what was wrong and what is expected; no traceback needed."""
