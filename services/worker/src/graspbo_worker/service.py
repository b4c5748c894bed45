"""The grasp-worker service: one stateless evaluator answering trial requests over Zenoh.

    graspbo worker --connect tcp/127.0.0.1:7447 [--id NAME]

The worker declares a liveliness token ``graspbo/v1/worker/<id>/alive`` (with a short lease,
so a frozen worker disappears within about a second) and a queryable
``graspbo/v1/worker/<id>/trial``. Queries are queued by the Zenoh callback and evaluated one at
a time on the main thread, which also owns the simulator (PyBullet is not thread-safe). Every
query gets exactly one reply: a ``TrialResult``, or a ``TrialError`` for a request it cannot
serve or an evaluation that failed; then the query is dropped so the caller is released at
once. Nothing a request contains can stop the worker.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import functools
import logging
import math
import os
import queue
import signal
import socket
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from graspbo_common import keys
from graspbo_common.cli_types import (
    TIMEOUT_S,
    OneLineParser,
    add_log_level_argument,
    int_in,
)
from graspbo_common.errors import GraspboError
from graspbo_common.protocol import (
    ProtocolError,
    TrialError,
    TrialResult,
    WorkerInfo,
    decode_request,
    encode,
    non_finite_field,
)
from graspbo_common.zenoh_config import (
    DEFAULT_ENDPOINT,
    add_zenoh_config_argument,
    open_session,
    session_config,
    unanswered,
)

if TYPE_CHECKING:
    import zenoh

from graspbo_worker.asset_cache import AssetFetchError, MeshCache
from graspbo_worker.evaluator import TrialEvaluator

__all__ = ["WorkerService", "main"]

log = logging.getLogger("graspbo.worker")


PARENT_GONE_GRACE_S = 2.0
# How long a worker waits for a user's mesh (16 MiB at most) from the run's optimiser.
ASSET_TIMEOUT_S = 10.0


def fetch_asset(session: zenoh.Session, timeout_s: float, sha256: str) -> bytes:
    """The bytes the network answers for an asset's key, or :class:`AssetFetchError`."""
    key = keys.asset(sha256)
    refused: list[str] = []
    started = time.monotonic()
    for reply in session.get(key, timeout=timeout_s):
        if reply.ok is not None:
            return bytes(reply.ok.payload.to_bytes())
        if reply.err is not None:
            refused.append(reply.err.payload.to_string())
    waited_s = time.monotonic() - started
    raise AssetFetchError(
        f"cannot fetch mesh {sha256[:12]}… ({unanswered(key, timeout_s, waited_s, refused)}): "
        "the run's optimiser serves it while the run is live"
    )


class WorkerIdTakenError(GraspboError, RuntimeError):
    """Another live worker announces the same id."""


def _die_with_parent(parent_pid: int) -> None:
    # Linux: the kernel sends SIGTERM when the parent dies, even on SIGKILL.
    with contextlib.suppress(Exception):
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM)
    if os.getppid() != parent_pid:
        sys.exit(0)
    # SIGTERM only stops the worker between two trials: one in the middle of a long trial (a
    # robot's, or a slow objective) would finish it first and outlive the run. The watchdog
    # ends it a little after the orderly exit had its chance.
    threading.Thread(
        target=_exit_when_orphaned, args=(parent_pid,), name="parent-watchdog", daemon=True
    ).start()


def _exit_when_orphaned(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(0.2)
    time.sleep(PARENT_GONE_GRACE_S)
    log.warning("parent %d is gone and this worker did not stop: exiting now", parent_pid)
    os._exit(0)


class WorkerService:
    def __init__(
        self,
        worker_id: str,
        connect: list[str] | None,
        lease_ms: int = 1000,
        evaluator: TrialEvaluator | None = None,
        parent_pid: int | None = None,
        config_extra: dict[str, Any] | None = None,
        warmup: bool = True,
        config_file: Path | None = None,
        asset_timeout_s: float = ASSET_TIMEOUT_S,
    ) -> None:
        self.warmup = warmup
        self.asset_timeout_s = asset_timeout_s
        self.worker_id = keys.valid_id(worker_id)
        self.connect = connect
        self.lease_ms = lease_ms
        self.evaluator = evaluator or TrialEvaluator()
        self.parent_pid = parent_pid
        self.config_extra = config_extra
        self.config_file = config_file
        self.stop = threading.Event()
        self._queries: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.served = 0

    def _on_query(self, query: zenoh.Query) -> None:
        self._queries.put(query)

    def _on_serves(self, query: zenoh.Query) -> None:
        """Say what this worker evaluates (answered at once, beside a trial in progress)."""
        try:
            kind = type(self.evaluator)
            info = WorkerInfo(
                worker_id=self.worker_id,
                serves=tuple(self.evaluator.serves()),
                evaluator=f"{kind.__module__}:{kind.__qualname__}",
            )
            query.reply(query.key_expr, encode(info))
        except Exception:
            log.exception("could not say what worker %s serves", self.worker_id)
        finally:
            with contextlib.suppress(Exception):
                query.drop()

    def _refuse_a_taken_id(self, session: zenoh.Session) -> None:
        # Two workers on one key would both be asked, and both compute, every trial.
        replies = session.liveliness().get(keys.worker_alive(self.worker_id), timeout=2.0)
        if any(reply.ok is not None for reply in replies):
            raise WorkerIdTakenError(
                f"worker id {self.worker_id!r} is already serving on this router: give this "
                "worker another --id (or stop the other one)"
            )

    def serve(self) -> None:
        config = session_config(
            "client",
            self.connect,
            lease_ms=self.lease_ms,
            extra=self.config_extra,
            config_file=self.config_file,
        )
        with open_session(config, "client") as session:
            self._refuse_a_taken_id(session)
            self.evaluator.meshes.fetch = functools.partial(
                fetch_asset, session, self.asset_timeout_s
            )
            if self.warmup:
                # Build the world before announcing: the first trial should not pay for it.
                self.evaluator.simulator()
            try:
                with (
                    session.declare_queryable(keys.worker_trial(self.worker_id), self._on_query),
                    session.declare_queryable(keys.worker_serves(self.worker_id), self._on_serves),
                    session.liveliness().declare_token(keys.worker_alive(self.worker_id)),
                ):
                    log.info(
                        "worker %s serving on %s", self.worker_id, keys.worker_trial(self.worker_id)
                    )
                    self._serve_queries()
            finally:
                self.evaluator.close()

    def _serve_queries(self) -> None:
        """Answer queries one at a time until stopped or the parent process is gone."""
        while not self.stop.is_set():
            if self.parent_pid is not None and os.getppid() != self.parent_pid:
                log.info("parent %d is gone; worker %s exits", self.parent_pid, self.worker_id)
                return
            try:
                query = self._queries.get(timeout=0.2)
            except queue.Empty:
                continue
            self._answer(query)

    def _answer(self, query: zenoh.Query) -> None:
        key = str(query.key_expr)
        try:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            try:
                request = decode_request(payload)
            except ProtocolError as exc:
                log.warning("dropping malformed request on %s: %s", key, exc)
                query.reply_err(f"malformed trial request: {exc}".encode())
                return
            reply = self._evaluate(request)
            try:
                payload = encode(reply)
            except Exception as exc:
                payload = encode(
                    TrialError(
                        run_id=request.run_id,
                        trial=request.trial,
                        attempt=request.attempt,
                        worker_id=self.worker_id,
                        error=f"result does not encode: {exc}",
                    )
                )
            query.reply(query.key_expr, payload)
            self.served += 1
        except Exception:
            log.exception("could not answer a query on %s", key)
        finally:
            with contextlib.suppress(Exception):
                query.drop()

    def _evaluate(self, request: Any) -> TrialResult | TrialError:
        base = {
            "run_id": request.run_id,
            "trial": request.trial,
            "attempt": request.attempt,
            "worker_id": self.worker_id,
        }
        try:
            evaluation = self.evaluator.evaluate(request)
        except GraspboError as exc:
            kind: Literal["evaluation", "bad_request"] = (
                "evaluation" if type(exc).__name__ == "EvaluationError" else "bad_request"
            )
            return TrialError(**base, error=str(exc), kind=kind)
        except (Exception, SystemExit) as exc:
            # SystemExit too: an allowed objective that calls sys.exit() fails its trial; it
            # does not end the worker (a request may not stop the service).
            log.exception("trial %d of run %s failed", request.trial, request.run_id)
            return TrialError(**base, error=f"{type(exc).__name__}: {exc}", kind="evaluation")
        if not math.isfinite(evaluation.value):
            return TrialError(
                **base, error=f"objective returned {evaluation.value}", kind="non_finite"
            )
        bad = _non_finite(evaluation)
        if bad is not None:
            # A failed evaluation, not a reply the optimiser would call malformed and count
            # against this worker: the numbers are wrong, not the worker.
            return TrialError(
                **base, error=f"the evaluation produced a non-finite {bad}", kind="non_finite"
            )
        return TrialResult(
            **base,
            value=evaluation.value,
            seconds=evaluation.seconds,
            value_noise_free=evaluation.value_noise_free,
            diagnostics=evaluation.diagnostics,
            grasp=evaluation.grasp,
            feasible=evaluation.feasible,
        )


def _non_finite(evaluation: Any) -> str | None:
    """The first of an evaluation's reported numbers that is NaN or infinite, named."""
    if evaluation.value_noise_free is not None and not math.isfinite(evaluation.value_noise_free):
        return f"value_noise_free={evaluation.value_noise_free}"
    return non_finite_field(evaluation.diagnostics, "diagnostics") or non_finite_field(
        evaluation.grasp, "grasp"
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"router endpoint (repeatable; default {DEFAULT_ENDPOINT})",
    )
    parser.add_argument("--id", default=None, help="worker id (default: host-pid)")
    parser.add_argument(
        "--lease-ms",
        type=int_in(100, 60_000),
        default=1000,
        help="liveliness lease announced to the router (default 1000; 100 to 60000: a "
        "worker frozen for longer than a minute is gone)",
    )
    parser.add_argument("--assets", type=Path, default=None, help="assets directory")
    parser.add_argument(
        "--asset-cache",
        type=Path,
        default=None,
        metavar="DIR",
        help="where fetched user meshes are kept (default $GRASPBO_ASSET_CACHE or "
        "~/.cache/graspbo/assets)",
    )
    parser.add_argument(
        "--asset-timeout",
        type=TIMEOUT_S,
        default=ASSET_TIMEOUT_S,
        metavar="S",
        help=TIMEOUT_S.help(
            f"how long to wait for a user's mesh from the optimiser (default {ASSET_TIMEOUT_S:g})"
        ),
    )
    parser.add_argument(
        "--no-warmup",
        action="store_true",
        help="do not build the simulator before announcing the worker",
    )
    _add_serving_arguments(parser)


def _add_serving_arguments(parser: argparse.ArgumentParser) -> None:
    """What the worker serves, and how it runs."""
    parser.add_argument(
        "--allow",
        action="append",
        default=[],
        metavar="MODULE:FUNCTION",
        help="a user objective this worker may import and call (repeatable; imported at "
        "start, and the simulator is then not built until a grasp is asked for)",
    )
    parser.add_argument(
        "--evaluator",
        default=None,
        metavar="MODULE:CLASS",
        help="serve trials with this graspbo_worker.evaluator.TrialEvaluator subclass (a "
        "robot's: it overrides evaluate_grasp) in place of the simulator",
    )
    add_zenoh_config_argument(parser)
    parser.add_argument("--parent-pid", type=int_in(1, 2**22), default=None, help=argparse.SUPPRESS)
    add_log_level_argument(parser, "INFO")
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="options from a file (option = value); the command line overrides it",
    )


def _allowed(names: list[str]) -> list[str]:
    """``--allow``'s objectives, each imported now: a typo or a module that fails to import
    stops the worker before it announces itself, not at the first trial."""
    from graspbo_common.objective import import_function

    for name in names:
        if ":" not in name:
            raise GraspboError(f"--allow {name!r}: expected MODULE:FUNCTION, e.g. mypkg.cost:f")
        try:
            import_function(name)
        except GraspboError as exc:
            raise GraspboError(f"--allow {name!r}: {exc}") from None
    return names


def _evaluator(args: argparse.Namespace) -> TrialEvaluator:
    """The worker's evaluator: ``--evaluator MODULE:CLASS`` (a :class:`TrialEvaluator`
    subclass, e.g. a robot's), else the simulator's."""
    kind: type[TrialEvaluator] = TrialEvaluator
    if args.evaluator is not None:
        from graspbo_common.objective import import_function

        try:
            found = import_function(args.evaluator)
        except GraspboError as exc:
            raise GraspboError(f"--evaluator {args.evaluator!r}: {exc}") from None
        if not (isinstance(found, type) and issubclass(found, TrialEvaluator)):
            raise GraspboError(
                f"--evaluator {args.evaluator!r} is a {type(found).__name__}, not a subclass of "
                "graspbo_worker.evaluator.TrialEvaluator"
            )
        kind = found
    return kind(
        assets_dir=args.assets,
        allowed=frozenset(_allowed(args.allow)),
        meshes=MeshCache(args.asset_cache),
    )


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=args.log_level, format="%(asctime)s %(name)s %(message)s")
    if args.parent_pid is not None:
        _die_with_parent(args.parent_pid)
    worker_id = args.id or f"{socket.gethostname()}-{os.getpid()}"
    try:
        evaluator = _evaluator(args)
    except GraspboError as exc:
        print(f"graspbo worker: error: {exc}", file=sys.stderr)
        return 2
    service = WorkerService(
        worker_id,
        args.connect or (None if args.zenoh_config else [DEFAULT_ENDPOINT]),
        args.lease_ms,
        evaluator,
        args.parent_pid,
        # The simulator is built before announcing only for a worker meant for grasps: one
        # that serves a robot's function or evaluator never loads PyBullet unless asked to.
        warmup=not (args.no_warmup or args.allow or args.evaluator),
        config_file=args.zenoh_config,
        asset_timeout_s=args.asset_timeout,
    )

    def stop(signum: int, _frame: Any) -> None:
        service.stop.set()

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    started = time.perf_counter()
    try:
        service.serve()
    except GraspboError as exc:
        # One line, as `graspbo worker` prints it, also under `python -m graspbo_worker.service`
        # (what worker-only hosts, their systemd units and the worker image run).
        print(f"graspbo worker: error: {exc}", file=sys.stderr)
        return 2
    log.info(
        "worker %s served %d trials in %.1f s",
        worker_id,
        service.served,
        time.perf_counter() - started,
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(
        prog="graspbo-worker",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_arguments(parser)
    given = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(given)
    if args.config is not None:
        from graspbo_common.config_file import config_arguments

        try:
            args = parser.parse_args([*config_arguments(parser, args.config, given), *given])
        except GraspboError as exc:
            print(f"graspbo-worker: error: {exc}", file=sys.stderr)
            return 2
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
