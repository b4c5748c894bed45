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

    from graspbo import experiments, launch, show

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
    show.register(sub)
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("graspbo")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown"


def _with_config(
    parser: argparse.ArgumentParser, argv: list[str], args: argparse.Namespace
) -> argparse.Namespace:
    """Parse again with ``--config``'s options placed before the command line's (which
    override them); ``args.command_line`` keeps the options as given, for config.toml."""
    command = args.command
    at = argv.index(command) + 1
    given = argv[at:]
    sub = _subparser(parser, command)
    args.command_line, args.parser_of_command = given, sub
    if getattr(args, "config", None) is None:
        return args
    from graspbo_common.config_file import config_arguments

    tokens = config_arguments(sub, args.config, given)
    again = parser.parse_args([*argv[:at], *tokens, *given])
    again.command_line, again.parser_of_command = [*tokens, *given], sub
    return again


def _subparser(parser: argparse.ArgumentParser, command: str) -> argparse.ArgumentParser:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices[command]  # type: ignore[no-any-return]
    raise KeyError(command)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    try:
        args = _with_config(parser, argv, args)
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
