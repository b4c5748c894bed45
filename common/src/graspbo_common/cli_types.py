"""argparse ``type=`` converters that check a number's range where it is parsed, so a bad
value is a one-line usage error naming the option, never a traceback further on."""

from __future__ import annotations

import argparse
import logging
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NoReturn

__all__ = [
    "LOG_LEVELS",
    "NOISE_OUTPUT",
    "NOISE_POSITION_M",
    "NOISE_ROTATION_RAD",
    "TIMEOUT_S",
    "WORKERS_PER_CORE",
    "FloatRange",
    "OneLineParser",
    "add_noise_arguments",
    "finite_float",
    "int_at_least",
    "int_in",
    "log_level",
    "max_workers",
    "non_negative_float",
    "port",
    "positive_float",
    "worker_count",
]


def int_at_least(low: int) -> Callable[[str], int]:
    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected an integer >= {low}, got {text!r}"
            ) from None
        if value < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, got {value}")
        return value

    convert.__name__ = f"integer >= {low}"
    return convert


def int_in(low: int, high: int) -> Callable[[str], int]:
    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"expected an integer from {low} to {high}, got {text!r}"
            )
        return value

    convert.__name__ = f"integer in [{low}, {high}]"
    return convert


def _float(text: str, expected: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text}")
    return value


def finite_float(text: str) -> float:
    return _float(text, "a finite number")


def positive_float(text: str) -> float:
    value = _float(text, "a finite number > 0")
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text}")
    return value


def non_negative_float(text: str) -> float:
    value = _float(text, "a finite number >= 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text}")
    return value


@dataclass(frozen=True)
class FloatRange:
    """A finite number in ``[low, high]`` (``(low, high]`` when ``low_open``): an argparse
    ``type=``, whose :meth:`describe` goes into the option's ``--help`` so that the range a
    command refuses is the range it documents. An upper bound on every such option: a value
    like 1e300 passes any lower bound and then overflows a timer or turns a simulation into
    NaN far from the option that caused it."""

    low: float
    high: float
    low_open: bool = False
    unit: str = ""

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}]{unit}"

    def expected(self) -> str:
        return f"a finite number in {self.describe()}"

    def __call__(self, text: str) -> float:
        value = _float(text, self.expected())
        below = value <= self.low if self.low_open else value < self.low
        if below or value > self.high:
            raise argparse.ArgumentTypeError(f"expected {self.expected()}, got {text}")
        return value

    def help(self, text: str) -> str:
        """``text`` with the range appended, for ``add_argument(help=...)``."""
        return f"{text} (in {self.describe()})".replace("%", "%%")


# An object is a few centimetres across: a pose error of a metre, or of more than half a turn,
# already misses every grasp; beyond them a simulation gets NaN poses, not an answer.
NOISE_POSITION_M = FloatRange(0.0, 1.0, unit="m")
NOISE_ROTATION_RAD = FloatRange(0.0, math.pi, unit="rad")
# Grasp qualities are below 1; a sigma of 10 drowns any signal already.
NOISE_OUTPUT = FloatRange(0.0, 10.0)
# A day: any longer wait is a mistake, and a timer of 1e300 s overflows.
TIMEOUT_S = FloatRange(0.0, 86400.0, low_open=True, unit="s")

# Integer options' upper bounds: beyond them a value is a typo, and a budget or a seed of 10^300
# overflows the protocol's 64-bit integers (a trial's noise seed is seed * 1_000_003 + trial).
SEED = int_in(0, 2**32 - 1)
TRIALS = int_in(1, 1_000_000)
ATTEMPTS = int_in(1, 100)

WORKERS_PER_CORE = 4


def max_workers() -> int:
    """More worker processes than this only take turns on the cores, and each holds a
    simulator's memory: ten thousand of them is a fork bomb, not a setting."""
    return WORKERS_PER_CORE * (os.cpu_count() or 1)


def worker_count(text: str) -> int:
    cap = max_workers()
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or not 1 <= value <= cap:
        raise argparse.ArgumentTypeError(
            f"expected an integer from 1 to {cap} ({WORKERS_PER_CORE} per core, "
            f"{os.cpu_count() or 1} cores here), got {text!r}"
        )
    return value


worker_count.__name__ = "worker count"

LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL")


def log_level(text: str) -> int:
    if text.upper() not in LOG_LEVELS:
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(LOG_LEVELS)}, got {text!r}")
    return int(logging.getLevelName(text.upper()))


def add_log_level_argument(parser: Any, default: str) -> None:
    """``--log-level`` of a long-running command, with its choices."""
    parser.add_argument(
        "--log-level",
        type=log_level,
        default=int(logging.getLevelName(default)),
        metavar="LEVEL",
        help=f"{', '.join(LOG_LEVELS)} (default {default})",
    )


def add_noise_arguments(g: Any, output: bool = True) -> None:
    """The pose noise (and the quality's) of every command that executes grasps."""
    g.add_argument(
        "--noise-position-m",
        type=NOISE_POSITION_M,
        default=0.0,
        metavar="S",
        help=NOISE_POSITION_M.help("sigma of the executed hand position"),
    )
    g.add_argument(
        "--noise-rotation-rad",
        type=NOISE_ROTATION_RAD,
        default=0.0,
        metavar="S",
        help=NOISE_ROTATION_RAD.help("sigma of the executed hand rotation"),
    )
    if output:
        g.add_argument(
            "--noise-output",
            type=NOISE_OUTPUT,
            default=0.0,
            metavar="S",
            help=NOISE_OUTPUT.help("sigma of the measured quality"),
        )


def port(text: str) -> int:
    value = int_at_least(0)(text)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"expected a port 0-65535, got {value}")
    return value


class OneLineParser(argparse.ArgumentParser):
    """A parser whose usage errors are one line, as graspbo's other errors are
    (``graspbo run: error: argument --seed: expected an integer >= 0, got -1``); ``--help``
    still shows the usage. Subparsers made with ``add_parser`` are of the same class."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")
