"""What a run tells its observers (the Rerun recording, progress displays, experiments).

The service calls these hooks from its one thread, after the journal has the change.
Observers must not raise: an exception is logged and the observer is dropped, the run goes on.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from graspbo_common.protocol import TrialResult

    from graspbo_optimizer.optimizer import Optimizer

__all__ = ["RunObserver"]


class RunObserver:
    """Base class with no-op hooks; override the ones you need."""

    def run_started(self, settings: Any, optimizer: Optimizer) -> None:
        """``settings`` is the run's :class:`~graspbo_optimizer.service.RunSettings`."""

    def worker_joined(self, worker: str) -> None: ...

    def worker_lost(self, worker: str, trial: int | None) -> None: ...

    def trial_issued(
        self, trial: int, attempt: int, worker: str, reissue_reason: str | None
    ) -> None: ...

    def trial_completed(self, trial: int, result: TrialResult, optimizer: Optimizer) -> None: ...

    def trial_failed(self, trial: int, error: str, optimizer: Optimizer) -> None: ...

    def run_stopped(self, reason: str, summary: dict[str, Any]) -> None: ...

    def close(self) -> None: ...
