"""The ``graspbo`` command: one entry point whose subcommands live with the service they run.

Each service's ``cli`` module registers its subcommands and imports its heavy dependencies
(PyBullet, SciPy, Zenoh) only inside the handlers, so ``graspbo optimize`` never loads the
simulator and ``graspbo evaluate`` never loads the Gaussian process.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from graspbo_common.cli_types import OneLineParser
from graspbo_common.errors import GraspboError


def build_parser() -> argparse.ArgumentParser:
    import graspbo_optimizer.cli
    import graspbo_optimizer.journal_cli
    import graspbo_worker.cli

    from graspbo import experiments, launch

    parser = OneLineParser(
        prog="graspbo",
        description="Find good robot grasps by Bayesian optimisation (GP + EI + DIRECT).",
    )
    parser.add_argument("--version", action="version", version=f"graspbo {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    graspbo_optimizer.cli.register(sub)
    graspbo_optimizer.journal_cli.register(sub)
    graspbo_worker.cli.register(sub)
    launch.register(sub)
    experiments.register(sub)
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("graspbo")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown"


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except GraspboError as exc:
        print(f"graspbo {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"graspbo {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`graspbo objects --json | head`): end quietly, as a shell
        # tool would on SIGPIPE; the interpreter's flush at exit must not raise again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
