"""The optimiser service: holds the BO state and keeps every live worker busy over Zenoh.

One thread owns the :class:`~graspbo_optimizer.optimizer.Optimizer`; everything else only
puts events on a queue: the liveliness callback, and reply threads that drain the reply
channel of each query in flight (one thread per query at a time, kept for the next). A
Python callback per query would cost a thread start in zenoh-python (~0.25 ms); a FIFO
channel read by a standing thread nearly halves the round trip
(``bench/bench_zenoh_reply.py``).
The loop:

1. workers are discovered through their liveliness tokens (``graspbo/v1/worker/*/alive``);
2. each idle worker gets one trial on its own key (``graspbo/v1/worker/<id>/trial``): a trial
   waiting to be re-issued first, else a new ``ask()`` (pending-aware: the GP believes its own
   mean at every trial in flight, so parallel trials spread out);
3. a reply is matched by (trial, attempt): a late duplicate of an earlier attempt is dropped;
4. a trial whose worker vanished (token gone, or the query ended without a reply) or whose
   reply missed its deadline is re-issued with attempt + 1 to another worker; after
   ``max_attempts`` it is recorded as failed. A request the worker rejects as invalid fails
   at once (retrying it elsewhere would fail the same way);
5. every state change is journaled (``trials.jsonl``, fsynced) before it counts, and
   published on ``graspbo/v1/run/<run_id>/event``.

The run ends when the optimiser's stop rule fires (EI spent, or the trial budget) and nothing
is left in flight, or when asked to stop (Ctrl-C): the journal then still holds every trial
that was issued, and ``--resume`` re-issues the ones that never came back.
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import json
import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import msgspec
import zenoh
from graspbo_common import keys
from graspbo_common.errors import GraspboError
from graspbo_common.protocol import (
    ObjectiveSpec,
    ProtocolError,
    TrialError,
    TrialEvent,
    TrialEventKind,
    TrialRequest,
    TrialResult,
    decode_reply,
    decode_worker_info,
    encode,
)
from graspbo_common.space import ParameterSpace
from graspbo_common.writable import write_atomically

from graspbo_optimizer import object_asset
from graspbo_optimizer.journal import Journal, JournalError, JournalWriteError, replay
from graspbo_optimizer.observer import RunObserver
from graspbo_optimizer.optimizer import BOConfig, Optimizer, Strategy
from graspbo_optimizer.robustness import DEFAULT_EXECUTIONS, report_robustness
from graspbo_optimizer.study import bo_config_from_dict

__all__ = ["OptimizerService", "RunSettings", "ServiceError"]

JOURNAL_FAILED = "journal write failed"
QUARANTINE_STRIKES = 3
QUARANTINE_S = 30.0
# How long a joining worker has to say what it serves; one that does not (an older worker) is
# used for every objective, as before.
SERVES_TIMEOUT_S = 5.0

log = logging.getLogger("graspbo.optimizer")


class ServiceError(GraspboError, RuntimeError):
    """The run cannot go on (no workers, a journal that does not match)."""


@dataclass(frozen=True)
class RunSettings:
    """Everything that defines a run; stored in the journal's first line for ``--resume``."""

    run_id: str
    objective: ObjectiveSpec
    space: ParameterSpace
    strategy: Strategy = "bo"
    seed: int = 0
    bo_config: BOConfig = field(default_factory=BOConfig)
    max_trials: int = 60
    trial_timeout_s: float = 60.0
    max_attempts: int = 3
    wait_for_workers_s: float = 120.0
    journal_fsync: bool = True
    # A grasp run's chosen grasp is executed this many times under pose noise when it stops
    # (robustness.py); 0 skips that.
    report_executions: int = DEFAULT_EXECUTIONS
    # A user's mesh (the objective names its hash): kept as a file in the run folder, not in
    # the journal; None on resume, where the file is read back.
    object_asset: bytes | None = field(default=None, repr=False, compare=False)

    def to_json(self) -> dict[str, Any]:
        config = asdict(self.bo_config)
        return {
            "run_id": self.run_id,
            "objective": msgspec.to_builtins(self.objective),
            "space": self.space.to_dict(),
            "strategy": self.strategy,
            "seed": self.seed,
            "bo_config": config,
            "max_trials": self.max_trials,
            "trial_timeout_s": self.trial_timeout_s,
            "max_attempts": self.max_attempts,
            "wait_for_workers_s": self.wait_for_workers_s,
            "journal_fsync": self.journal_fsync,
            "report_executions": self.report_executions,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RunSettings:
        config = dict(data["bo_config"])
        # A journal from before the failure model learnt from nothing: it resumes as it ran.
        config.setdefault("failure_model", "none")
        space = ParameterSpace.from_dict(data["space"])
        return cls(
            run_id=data["run_id"],
            objective=msgspec.convert(_inline_space_file(data["objective"], space), ObjectiveSpec),
            space=space,
            strategy=data["strategy"],
            seed=data["seed"],
            bo_config=bo_config_from_dict(config),
            max_trials=data["max_trials"],
            trial_timeout_s=data["trial_timeout_s"],
            max_attempts=data["max_attempts"],
            wait_for_workers_s=data.get("wait_for_workers_s", 120.0),
            journal_fsync=data.get("journal_fsync", True),
            report_executions=data.get("report_executions", DEFAULT_EXECUTIONS),
        )


def _inline_space_file(objective: dict[str, Any], space: ParameterSpace) -> dict[str, Any]:
    """A run record's objective as protocol 2 has it. Runs journaled under protocol 1 named
    their ``--space`` file (``space_file``) for the workers to read; their run record holds
    the space the optimiser read from it, which is what the run's trials were asked in. That
    space travels inline now: the file is not read again (it may have changed, or have been
    named relative to another working directory)."""
    if "space_file" not in objective:
        return objective
    legacy = dict(objective)
    if legacy.pop("space_file") is not None:
        legacy["space"] = msgspec.to_builtins(ObjectiveSpec.inline(space))
    return legacy


def settings_of_header(header: dict[str, Any], path: Path) -> RunSettings:
    """The settings in a journal's run record; a one-line error if they do not make a run."""
    try:
        return RunSettings.from_json(header["settings"])
    except (KeyError, TypeError, ValueError, AttributeError, msgspec.ValidationError) as exc:
        raise JournalError(
            f"{path}:1 run record's settings cannot be read ({type(exc).__name__}: {exc})"
        ) from None


@dataclass
class _InFlight:
    attempt: int
    worker: str
    sent: float
    deadline: float
    answered: bool = False


@dataclass
class Progress:
    complete: int
    failed: int
    in_flight: int
    workers: int
    best: float | None
    max_trials: int


@dataclass(frozen=True)
class _Joined:
    worker: str


@dataclass(frozen=True)
class _Left:
    worker: str


@dataclass(frozen=True)
class _Reply:
    trial: int
    attempt: int
    worker: str
    ok: bool  # False: the worker's query answered with an error payload
    payload: bytes


@dataclass(frozen=True)
class _Done:
    """A query's reply channel ended (after its replies, or with none)."""

    trial: int
    attempt: int
    worker: str


@dataclass(frozen=True)
class _Serves:
    """What a joining worker said it serves (None: it did not answer)."""

    worker: str
    serves: tuple[str, ...] | None


_LoopEvent = _Joined | _Left | _Reply | _Done | _Serves


class _ReplyThreads:
    """Standing threads that turn each query's reply channel into events on the loop's queue.

    Every query in flight has a thread of its own (a worker that froze and came back must
    not hold up the next query behind its old one); a thread that is done waits for the next.
    """

    def __init__(self, events: queue.SimpleQueue[_LoopEvent]) -> None:
        self._events = events
        self._inbox: queue.SimpleQueue[tuple[Iterable[zenoh.Reply], int, int, str] | None] = (
            queue.SimpleQueue()
        )
        self._lock = threading.Lock()
        self._idle = 0
        self._threads = 0

    def follow(self, replies: Iterable[zenoh.Reply], trial: int, attempt: int, worker: str) -> None:
        """Forward the replies of one query, then a ``done`` event when it ends."""
        with self._lock:
            if self._idle:
                self._idle -= 1  # a waiting thread will take it
            else:
                self._threads += 1
                threading.Thread(
                    target=self._run, name=f"replies-{self._threads}", daemon=True
                ).start()
        self._inbox.put((replies, trial, attempt, worker))

    def close(self) -> None:
        for _ in range(self._threads):
            self._inbox.put(None)

    def _run(self) -> None:
        while (item := self._inbox.get()) is not None:
            replies, trial, attempt, worker = item
            try:
                for reply in replies:
                    ok = reply.ok is not None
                    sample = reply.ok if ok else reply.err
                    if sample is None:  # neither a sample nor an error: nothing to hand on
                        continue
                    self._events.put(_Reply(trial, attempt, worker, ok, sample.payload.to_bytes()))
            except Exception as exc:  # the session closed under the query
                log.debug("replies to trial %d from %s ended: %s", trial, worker, exc)
            with self._lock:
                # Idle before the loop hears of it: the worker's next query reuses this thread.
                self._idle += 1
            self._events.put(_Done(trial, attempt, worker))


class OptimizerService:
    """Runs one optimisation over the workers reachable through ``session``."""

    def __init__(
        self,
        session: zenoh.Session,
        settings: RunSettings,
        run_dir: Path,
        on_progress: Callable[[Progress], None] | None = None,
        observers: list[RunObserver] | None = None,
    ) -> None:
        self.session = session
        self.settings = settings
        self.run_dir = Path(run_dir)
        self.on_progress = on_progress
        self.observers: list[RunObserver] = list(observers or [])
        self.optimizer = Optimizer(
            settings.space, settings.strategy, settings.seed, settings.bo_config
        )
        self.stop_requested = threading.Event()
        self.worker_failure = False
        # Set when the journal could not be written (the run then stops) or summary.json.
        self.journal_failure: JournalWriteError | None = None
        self.summary_failure: str | None = None
        self.robust: dict[str, Any] | None = None  # the chosen grasp under pose noise
        # SimpleQueue (C) wakes the loop ~0.1 ms sooner than queue.Queue (Python condition).
        self._events: queue.SimpleQueue[_LoopEvent] = queue.SimpleQueue()
        self._replies = _ReplyThreads(self._events)
        self._workers: dict[str, tuple[int, int] | None] = {}  # id -> (trial, attempt) or idle
        self._in_flight: dict[int, _InFlight] = {}
        self._open_in_journal: set[int] = set()  # issued in the journal, not yet ended there
        self._attempts: dict[int, int] = {}
        # (trial, reason, worker that failed it): re-issued to another worker when there is one.
        self._reissue: collections.deque[tuple[int, str, str | None]] = collections.deque()
        # Consecutive failures per worker; three in a row quarantine it for a while, so a
        # broken or hostile worker cannot burn every trial's attempts.
        self._strikes: collections.Counter[str] = collections.Counter()
        self._quarantine: dict[str, float] = {}
        self._stopped_by: str | None = None
        self._workers_seen: set[str] = set()
        # Joined workers until they say what they serve (then usable, or not for this run).
        self._unsure: set[str] = set()
        self._not_serving: dict[str, tuple[str, ...]] = {}
        self._serving_seen = False
        self.counts = collections.Counter[str]()
        self.started = time.time()
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.journal_path = self.run_dir / "trials.jsonl"
        self._journal: Journal | None = None
        self._event_key = keys.run_event(settings.run_id)
        self._object_data: bytes | None = None

    # ------------------------------------------------------------------ setup
    def start_new(self) -> None:
        if self.settings.object_asset is not None:
            object_asset.save_object_asset(self.run_dir, self.settings.object_asset)
            self._object_data = self.settings.object_asset
        self._journal = Journal.create(self.journal_path)
        self._journal.append("run", settings=self.settings.to_json(), started=self.started)

    @classmethod
    def resume(
        cls,
        session: zenoh.Session,
        run_dir: Path,
        max_trials: int | None = None,
        overrides: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> OptimizerService:
        """Rebuild the optimiser from ``run_dir/trials.jsonl`` and continue the run.

        The run's lock is taken before the journal is read, so no two processes resume the
        same state; it is held until :meth:`run` ends (or :meth:`close`)."""
        journal, records = Journal.resume(Path(run_dir) / "trials.jsonl")
        try:
            changes = {**(overrides or {})}
            if max_trials is not None:
                changes["max_trials"] = max_trials
            service = cls._replayed(session, run_dir, records, changes, **kwargs)
            service._object_data = service._object_asset()  # before the journal says resumed
        except BaseException:
            journal.close()
            raise
        service._journal = journal
        journal.append(
            "resumed",
            completed=service.counts["complete"],
            requeued=len(service._reissue),
            max_trials=service.settings.max_trials,
            **{k: v for k, v in changes.items() if k != "max_trials"},
        )
        return service

    @classmethod
    def _replayed(
        cls,
        session: zenoh.Session,
        run_dir: Path,
        records: list[dict[str, Any]],
        changes: dict[str, Any],
        **kwargs: Any,
    ) -> OptimizerService:
        header, trials, _ = replay(records)
        settings = settings_of_header(header, Path(run_dir) / "trials.jsonl")
        if changes:
            settings = dataclasses.replace(settings, **changes)
        service = cls(session, settings, run_dir, **kwargs)
        opt = service.optimizer
        for k in sorted(trials):
            history = trials[k]
            if k != len(opt.trials):
                raise JournalError(f"journal skips trial {len(opt.trials)}: cannot resume")
            if history.state == "completed":
                opt.add_trial(
                    history.params, history.value, feasible=history.result.get("feasible", True)
                )
                service.counts["complete"] += 1
            elif history.state == "failed":
                opt.add_trial(history.params, error=history.error or "failed")
                service.counts["failed"] += 1
            else:
                opt.add_trial(history.params)
                service._attempts[k] = history.attempt + 1
                service._reissue.append((k, "in flight when the run stopped", None))
                service._open_in_journal.add(k)
            service._attempts.setdefault(k, history.attempt)
        return service

    @classmethod
    def rewrite_summary(cls, run_dir: Path) -> str | None:
        """Write ``summary.json`` of a finished run anew from its journal, holding the run's
        lock (a process killed between the stopped record and the summary left none, or
        half of one). Why it could not be written, or None.

        The counts, the seconds and the workers are those of the part of the run that
        stopped (since its last start or resume), as the lost summary had them; the
        hyperparameters are fitted anew to the same observations."""
        journal, records = Journal.resume(Path(run_dir) / "trials.jsonl")
        try:
            since = max(i for i, r in enumerate(records) if r["event"] in ("run", "resumed"))
            stopped = records[-1] if records[-1]["event"] == "stopped" else None
            if stopped is None:
                raise JournalError(f"{journal.path}: the run did not stop: resume it instead")
            service = cls._replayed(None, run_dir, records, {})  # type: ignore[arg-type]
            part = records[since + 1 :]
            service.robust = stopped.get("robust")
            service.counts["reissued"] = sum(r["event"] == "reissued" for r in part)
            service._workers_seen = {r["worker"] for r in part if r.get("worker")}
            if service.optimizer.n_complete >= 2:
                with contextlib.suppress(Exception):  # the summary, not the model, matters
                    service.optimizer.model()
            summary = service.summary(stopped["reason"])
            seconds = float(stopped["t"]) - float(records[since]["t"])
            summary["seconds"] = seconds
            summary["trials_per_second"] = (
                service.counts["complete"] / seconds if seconds > 0 else None
            )
            summary["incumbent"] = stopped.get("incumbent", summary["incumbent"])
            summary["rewritten_from_journal"] = True
            return write_atomically(
                Path(run_dir) / "summary.json", (json.dumps(summary, indent=2) + "\n").encode()
            )
        finally:
            journal.close()

    def close(self) -> None:
        """Close the journal and free the run's lock (:meth:`run` does this at its end)."""
        if self._journal is not None:
            self._journal.close()

    # --------------------------------------------------------------- Zenoh side
    def _on_liveliness(self, sample: zenoh.Sample) -> None:
        worker = keys.worker_id_from_key(str(sample.key_expr))
        if worker is not None:
            joined = sample.kind == zenoh.SampleKind.PUT
            self._events.put(_Joined(worker) if joined else _Left(worker))

    def _send(self, trial: int, worker: str, reason: str | None) -> None:
        record = self.optimizer.record(trial)
        attempt = self._attempts.setdefault(trial, 0)
        request = TrialRequest(
            run_id=self.settings.run_id,
            trial=trial,
            attempt=attempt,
            objective=self.settings.objective,
            params=record.params,
            noise_seed=self.settings.seed * 1_000_003 + trial,
        )
        now = time.monotonic()
        timeout = self.settings.trial_timeout_s
        self._in_flight[trial] = _InFlight(attempt, worker, now, now + timeout)
        self._workers[worker] = (trial, attempt)

        replies = self.session.get(
            keys.worker_trial(worker),
            payload=encode(request),
            # Zenoh's own timeout is a backstop after ours: the deadline check below names
            # the cause, a bare end of the query could not.
            timeout=timeout + max(1.0, 0.2 * timeout),
        )
        self._replies.follow(replies, trial, attempt, worker)
        # Bookkeeping after the request is on its way: the worker starts meanwhile. The
        # reply is handled on this thread, so it always comes after these lines.
        if reason is None:
            self._log_event("issued", trial, attempt, worker, params=record.params)
        else:
            self.counts["reissued"] += 1
            self._log_event("reissued", trial, attempt, worker, params=record.params, reason=reason)
        self._notify(lambda o: o.trial_issued(trial, attempt, worker, reason))

    # ------------------------------------------------------------ bookkeeping
    def _log_event(
        self, event: TrialEventKind, trial: int, attempt: int, worker: str | None, **fields: Any
    ) -> None:
        assert self._journal is not None
        # A trial counts as done once its completed/failed line is on disk; issue lines are
        # flushed and reach the disk with the next fsync (0.2-4 ms here, with the disk's load; a
        # lost issue line only means the trial is asked again on resume).
        sync = self.settings.journal_fsync and event in ("completed", "failed")
        self._journal.append(
            event, sync=sync, trial=trial, attempt=attempt, worker=worker, **fields
        )
        if event in ("completed", "failed"):
            self._open_in_journal.discard(trial)
        else:
            self._open_in_journal.add(trial)
        with contextlib.suppress(Exception):
            self.session.put(
                self._event_key,
                encode(
                    TrialEvent(
                        run_id=self.settings.run_id,
                        event=event,
                        trial=trial,  # type: ignore[arg-type]
                        attempt=attempt,
                        worker_id=worker,
                        value=fields.get("value"),
                        reason=fields.get("reason") or fields.get("error"),
                    )
                ),
            )

    def _notify(self, hook: Callable[[RunObserver], None]) -> None:
        """Call ``hook(observer)`` on every observer; one that raises is dropped."""
        for observer in list(self.observers):
            try:
                hook(observer)
            except Exception:
                log.exception("observer %s failed; it is dropped", observer)
                self.observers.remove(observer)
                with contextlib.suppress(Exception):
                    observer.close()

    def _retry_or_fail(self, trial: int, reason: str, permanent: bool = False) -> None:
        flight = self._in_flight.pop(trial, None)
        attempt = flight.attempt if flight is not None else self._attempts.get(trial, 0)
        if flight is not None and not permanent:
            self._strikes[flight.worker] += 1
            if self._strikes[flight.worker] >= QUARANTINE_STRIKES:
                self._quarantine[flight.worker] = time.monotonic() + QUARANTINE_S
                log.warning(
                    "worker %s failed %d trials in a row: not used for %g s",
                    flight.worker,
                    self._strikes[flight.worker],
                    QUARANTINE_S,
                )
        if permanent or attempt + 1 >= self.settings.max_attempts:
            why = reason if permanent else f"{reason} (gave up after {attempt + 1} attempts)"
            self._fail(trial, attempt, flight.worker if flight else None, why)
        else:
            self._attempts[trial] = attempt + 1
            self._reissue.append((trial, reason, flight.worker if flight else None))
            log.info("trial %d will be re-issued: %s", trial, reason)

    def _fail(self, trial: int, attempt: int, worker: str | None, why: str) -> None:
        """The trial is done, failed: journaled, told to the optimiser and the observers."""
        self._log_event("failed", trial, attempt, worker, error=why)
        self.optimizer.tell_failed(trial, why)
        self.counts["failed"] += 1
        log.warning("trial %d failed: %s", trial, why)
        self._notify(lambda o: o.trial_failed(trial, why, self.optimizer))

    def _complete(self, trial: int, result: TrialResult) -> None:
        flight = self._in_flight.pop(trial)
        self._strikes[flight.worker] = 0
        value = result.value
        if not math.isfinite(value):
            self._fail(trial, flight.attempt, result.worker_id, f"worker returned {value}")
            return
        self._log_event(
            "completed",
            trial,
            flight.attempt,
            result.worker_id,
            value=value,
            value_noise_free=result.value_noise_free,
            seconds=result.seconds,
            diagnostics=result.diagnostics,
            round_trip_s=time.monotonic() - flight.sent,
            **({} if result.feasible else {"feasible": False}),
        )
        self.optimizer.tell(trial, value, result.feasible)
        self.counts["complete"] += 1
        self._notify(lambda o: o.trial_completed(trial, result, self.optimizer))

    def _handle(self, event: _LoopEvent) -> None:
        match event:
            case _Joined(worker=worker):
                self._on_joined(worker)
            case _Left(worker=worker):
                self._on_left(worker)
            case _Reply():
                self._on_reply(event)
            case _Done(trial=trial, attempt=attempt, worker=worker):
                self._on_done(trial, attempt, worker)
            case _Serves(worker=worker, serves=serves):
                self._on_serves(worker, serves)

    def _on_joined(self, worker: str) -> None:
        if worker not in self._workers:
            self._workers[worker] = None
            self._workers_seen.add(worker)
            self._ask_what_it_serves(worker)
            log.info("worker %s joined (%d live)", worker, len(self._workers))
            self._notify(lambda o: o.worker_joined(worker))

    def _ask_what_it_serves(self, worker: str) -> None:
        """Ask a joining worker what it serves, on a thread of its own; the answer comes to
        the loop as a ``_Serves`` event."""
        self._unsure.add(worker)

        def ask() -> None:
            serves = None
            try:
                for reply in self.session.get(keys.worker_serves(worker), timeout=SERVES_TIMEOUT_S):
                    if reply.ok is not None:
                        serves = decode_worker_info(reply.ok.payload.to_bytes()).serves
                        break
            except Exception as exc:  # malformed, or the session closed under the query
                log.info("worker %s did not say what it serves: %s", worker, exc)
            self._events.put(_Serves(worker, serves))

        threading.Thread(target=ask, name=f"serves-{worker}", daemon=True).start()

    def _on_serves(self, worker: str, serves: tuple[str, ...] | None) -> None:
        if worker not in self._unsure:
            return  # it left meanwhile
        self._unsure.discard(worker)
        name = self.settings.objective.name
        if serves is None:
            log.info("worker %s did not say what it serves: used for %s as it is", worker, name)
        elif name not in serves:
            self._not_serving[worker] = serves
            log.warning(
                "worker %s does not serve %s (it serves %s): not used by this run",
                worker,
                name,
                ", ".join(serves) or "nothing",
            )
            return
        self._serving_seen = True

    def _on_left(self, worker: str) -> None:
        self._unsure.discard(worker)
        self._not_serving.pop(worker, None)
        busy = self._workers.pop(worker, None)
        log.info("worker %s left (%d live)", worker, len(self._workers))
        self._notify(lambda o: o.worker_lost(worker, None if busy is None else busy[0]))
        if busy is not None:
            trial, attempt = busy
            flight = self._in_flight.get(trial)
            if flight is not None and flight.attempt == attempt and flight.worker == worker:
                self._retry_or_fail(trial, f"worker {worker} was lost mid-trial")

    def _on_reply(self, event: _Reply) -> None:
        trial, attempt, worker = event.trial, event.attempt, event.worker
        flight = self._in_flight.get(trial)
        if flight is None or flight.attempt != attempt or flight.worker != worker:
            log.info(
                "dropping a late reply for trial %d attempt %d from %s", trial, attempt, worker
            )
            return
        flight.answered = True
        if not event.ok:
            self._retry_or_fail(
                trial,
                f"worker {worker} answered with an error: "
                f"{event.payload.decode(errors='replace')[:200]}",
            )
            return
        try:
            reply = decode_reply(event.payload)
        except ProtocolError as exc:
            log.warning("malformed reply on %s: %s", keys.worker_trial(worker), exc)
            self._retry_or_fail(trial, f"malformed reply from {worker}: {exc}")
            return
        if (reply.run_id, reply.trial, reply.attempt) != (self.settings.run_id, trial, attempt):
            self._retry_or_fail(trial, f"{worker} answered a different trial")
        elif isinstance(reply, TrialError):
            # The worker did its job and the trial failed (the objective raised, the grasp
            # cannot be made, the request is invalid): another worker would fail the same
            # way, and the worker is no worse for it.
            self._strikes[worker] = 0
            self._retry_or_fail(trial, f"{worker}: {reply.error}", permanent=True)
        else:
            self._complete(trial, reply)

    def _on_done(self, trial: int, attempt: int, worker: str) -> None:
        if self._workers.get(worker) == (trial, attempt):
            self._workers[worker] = None
        flight = self._in_flight.get(trial)
        if flight is not None and flight.attempt == attempt and not flight.answered:
            self._retry_or_fail(trial, f"no reply from {worker} (it stopped or timed out)")

    def _check_deadlines(self) -> None:
        now = time.monotonic()
        for trial, flight in list(self._in_flight.items()):
            if now > flight.deadline:
                self._retry_or_fail(
                    trial,
                    f"{flight.worker} missed the {self.settings.trial_timeout_s:g} s deadline",
                )

    def _take_reissue(self, worker: str) -> tuple[int, str] | None:
        for i, (trial, reason, failed_on) in enumerate(self._reissue):
            if failed_on != worker or len(self._workers) == 1:
                del self._reissue[i]
                return trial, reason
        return None

    def _dispatch(self) -> None:
        now = time.monotonic()
        if self._stopped_by is None and len(self.optimizer.trials) >= self.settings.max_trials:
            # Not only when a worker is free: with every worker quarantined, none is.
            self._stopped_by = self.optimizer.stop_reason(self.settings.max_trials)
        idle = sorted(
            w
            for w, busy in self._workers.items()
            if busy is None
            and self._quarantine.get(w, 0.0) <= now
            and w not in self._unsure
            and w not in self._not_serving
        )
        for worker in idle:
            reissue = self._take_reissue(worker)
            if reissue is not None:
                self._send(reissue[0], worker, reissue[1])
                continue
            if self._stopped_by is not None:
                continue
            reason = self.optimizer.stop_reason(self.settings.max_trials)
            if reason == "budget" or (reason == "ei" and not self._in_flight):
                self._stopped_by = reason
                continue
            if reason == "ei":
                continue  # wait for the trials in flight: they may revive EI
            trial = self.optimizer.ask()
            self._attempts[trial.trial] = 0
            self._send(trial.trial, worker, None)

    def _progress(self) -> None:
        if self.on_progress is not None:
            best = self.optimizer.best
            self.on_progress(
                Progress(
                    complete=self.counts["complete"],
                    failed=self.counts["failed"],
                    in_flight=len(self._in_flight),
                    workers=len(self._workers),
                    best=None if best is None else best.value,
                    max_trials=self.settings.max_trials,
                )
            )

    # ------------------------------------------------------------------- loop
    def run(self) -> dict[str, Any]:
        if self._journal is None:
            self.start_new()
        self._notify(lambda o: o.run_started(self.settings, self.optimizer))
        liveliness = self.session.liveliness()
        reason = "interrupted"
        try:
            with (
                self._serving_the_object(),
                liveliness.declare_token(keys.optimizer_alive(self.settings.run_id)),
                liveliness.declare_subscriber(
                    keys.WORKER_ALIVE_ANY, self._on_liveliness, history=True
                ),
            ):
                reason = self._loop()
                self._report(reason)
        except JournalWriteError as exc:
            # Nothing more can count as done: stop, and say so once the rest is closed.
            self.journal_failure = exc
            reason = JOURNAL_FAILED
        finally:
            summary = self._finish(reason)
        return summary

    def _report(self, reason: str) -> None:
        """Execute the chosen grasp under pose noise (robustness.py) once a grasp run has
        stopped by itself."""
        chosen = self.optimizer.reported()
        if (
            reason in ("interrupted", JOURNAL_FAILED)
            or self.settings.objective.name != "grasp"
            or self.settings.report_executions < 1
            or chosen is None
            or self.stop_requested.is_set()
        ):
            return
        workers = sorted(self._workers)
        self.robust = report_robustness(
            self.session, workers, self.settings, dict(chosen["params"]),
            len(self.optimizer.trials),
        )  # fmt: skip

    def _object_asset(self) -> bytes | None:
        """The run's user mesh as its trial requests name it (None: a catalogue object)."""
        sha256 = self.settings.objective.object_sha256
        if sha256 is None:
            return None
        if self._object_data is None:
            self._object_data = object_asset.load_object_asset(self.run_dir, sha256)
        return self._object_data

    def _serving_the_object(self) -> contextlib.AbstractContextManager[None]:
        """Serve a user's mesh to the workers by its hash (nothing for a catalogue object)."""
        data = self._object_asset()
        sha256 = self.settings.objective.object_sha256
        if data is None or sha256 is None:
            return contextlib.nullcontext()
        return object_asset.serve(self.session, sha256, data)

    def _loop(self) -> str:
        """Handle events, check deadlines and dispatch until the run stops; why it stopped."""
        started = time.monotonic()
        while not self.stop_requested.is_set():
            try:
                timeout = 0.02 if self._workers else 0.2
                self._handle(self._events.get(timeout=timeout))
                while True:
                    self._handle(self._events.get_nowait())
            except queue.Empty:
                pass
            if time.monotonic() - started > self.settings.wait_for_workers_s:
                self._check_some_worker_serves()
            self._check_deadlines()
            self._dispatch()
            self._progress()
            if self._stopped_by is not None and not self._in_flight and not self._reissue:
                return self._stopped_by
        return "interrupted"

    def _check_some_worker_serves(self) -> None:
        """Past ``--wait-for-workers``: one line if no worker that serves the objective has
        joined (before any trial is sent to one that does not)."""
        wait = self.settings.wait_for_workers_s
        if not self._workers_seen:
            raise ServiceError(
                f"no worker joined within {wait:g} s: start workers with `graspbo worker "
                "--connect ENDPOINT`"
            )
        if self._serving_seen or not self._not_serving or self._unsure:
            return
        name = self.settings.objective.name
        served = sorted({s for serves in self._not_serving.values() for s in serves})
        how = "graspbo worker" + ("" if name == "grasp" else f" --allow {name}")
        n = len(self._not_serving)
        live = "the live worker serves" if n == 1 else f"the {n} live workers serve"
        raise ServiceError(
            f"no worker that serves {name} joined within {wait:g} s: {live} "
            f"{', '.join(served) or 'nothing'}; start one with `{how}`"
        )

    def _finish(self, reason: str) -> dict[str, Any]:
        """Journal the stop, write summary.json and close the observers, however it ended."""
        self._replies.close()
        assert self._journal is not None
        if reason not in ("interrupted", JOURNAL_FAILED):
            try:
                extra: dict[str, Any] = {} if self.robust is None else {"robust": self.robust}
                self._journal.append(
                    "stopped", reason=reason, incumbent=self.optimizer.reported(), **extra
                )
            except JournalWriteError as exc:
                self.journal_failure = exc  # the run's trials are all on disk all the same
        summary = self.summary(reason)
        self._journal.close()
        self._notify(lambda o: o.run_stopped(reason, summary))
        for observer in self.observers:
            with contextlib.suppress(Exception):
                observer.close()
        self.summary_failure = write_atomically(
            self.run_dir / "summary.json", (json.dumps(summary, indent=2) + "\n").encode()
        )
        return summary

    def _counts(self) -> dict[str, int]:
        """The trials as the journal has them (what a resume will find): after a failed write
        (a full disk) a trial is in flight if its issue record is on disk and its end is not."""
        in_flight = len(self._open_in_journal)
        return {
            "trials": self.counts["complete"] + self.counts["failed"] + in_flight,
            "complete": self.counts["complete"],
            "failed": self.counts["failed"],
            "reissued": self.counts["reissued"],
            "in_flight": in_flight,
        }

    def summary(self, stopped_by: str) -> dict[str, Any]:
        best = self.optimizer.best
        elapsed = time.time() - self.started
        return {
            "run_id": self.settings.run_id,
            "objective": msgspec.to_builtins(self.settings.objective),
            "strategy": self.settings.strategy,
            "seed": self.settings.seed,
            "stopped_by": stopped_by,
            "stop_detail": self.optimizer.stop_detail,
            "degenerate_fits": self.optimizer.degenerate_fits,
            "best": None if best is None else best.as_best(),
            "incumbent": self.optimizer.reported(),
            "robust": self.robust,
            "counts": self._counts(),
            "workers_seen": sorted(self._workers_seen),
            "seconds": elapsed,
            "trials_per_second": self.counts["complete"] / elapsed if elapsed > 0 else None,
            "hyperparameters": self.optimizer.hyperparameters.to_dict(),
        }
