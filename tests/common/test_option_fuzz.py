"""Every numeric option of every ``graspbo`` command, fuzzed: a value is either a finite number
of a sane size or refused while the command line is parsed, in one line, before anything runs
(issue 30's rerun of its probe). The options are found by walking the real parser, so an
option added later without a bounded converter fails here."""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graspbo.cli import build_parser, main

# The largest number any option takes (the seed, 2^32 - 1; scales up to 1e9).
SANE = 2.0**32
# Bounded once the command knows more than the option: a scan grid's size depends on its
# dimension (refused with its size before any array: tests/service/test_hostile_options.py).
BOUNDED_LATER = {("scan", "--grid")}
HOSTILE = [
    "nan", "NaN", "-nan", "inf", "-inf", "+inf", "Infinity", "1e300", "-1e300", "1e-300",
    "-1e-300", "-1", "0", "-0", "", " ", "x", "1e", "0x10", "1_000", "1" + "0" * 300,
    "-" + "9" * 400, "\u0661", "1,5", "2**40", "4294967296", "1e9999",
]  # fmt: skip


def _options() -> Iterator[tuple[str, str, argparse.Action]]:
    def walk(parser: argparse.ArgumentParser, path: str) -> Iterator[Any]:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    yield from walk(sub, f"{path} {name}".strip())
            elif action.option_strings and action.nargs != 0:
                yield path, action

    for command, action in walk(build_parser(), ""):
        if _numeric(action):
            yield command, action.option_strings[0], action


def _numeric(action: argparse.Action) -> bool:
    if action.type is None:
        default = action.default
        return isinstance(default, int | float) and not isinstance(default, bool)
    for probe in ("1", "0.5", "0", "100", "1000", "2e-4"):
        try:
            value = action.type(probe)  # type: ignore[operator]
        except (argparse.ArgumentTypeError, ValueError, TypeError):
            continue
        return isinstance(value, int | float) and not isinstance(value, bool)
    return False


OPTIONS = sorted(_options(), key=lambda o: (o[0], o[1]))
IDS = [f"{command} {flag}" for command, flag, _ in OPTIONS]


def _check(command: str, flag: str, action: argparse.Action, text: str) -> bool:
    """Whether ``text`` is accepted; if it is, it must be a sane finite number."""
    assert action.type is not None, f"{command} {flag} takes a number with no converter"
    try:
        value = action.type(text)  # type: ignore[operator]
    except (argparse.ArgumentTypeError, ValueError, TypeError):
        return False
    if action.choices is not None and value not in action.choices:
        return False
    assert isinstance(value, int | float) and math.isfinite(value), (command, flag, text, value)
    if (command, flag) not in BOUNDED_LATER:
        assert abs(value) <= SANE, (command, flag, text, value)
    return True


def test_the_walk_finds_the_options_it_is_meant_to() -> None:
    found = set(IDS)
    expected = {"run --seed", "run --max-trials", "optimize --xi", "scan --workers",
                "worker --lease-ms", "evaluate --object-mass-kg", "experiment --seeds"}  # fmt: skip
    assert expected <= found
    assert len(found) > 60


@pytest.mark.parametrize(("command", "flag", "action"), OPTIONS, ids=IDS)
def test_a_hostile_value_is_a_sane_number_or_refused_at_parse_time(
    command: str, flag: str, action: argparse.Action
) -> None:
    accepted = {text for text in HOSTILE if _check(command, flag, action, text)}
    # Python's own number syntax (1_000, an Arabic-Indic digit) and small values are numbers.
    sane = {"0", "-0", "-1", "1e-300", "-1e-300", "1_000", "\u0661"}
    if (command, flag) in BOUNDED_LATER:
        sane |= {"1" + "0" * 300, "4294967296"}
    assert accepted <= sane, accepted


@settings(max_examples=300, deadline=None)
@given(
    st.one_of(
        st.text(max_size=40),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.integers().map(str),
        st.integers(min_value=10**12).map(lambda n: f"{n}e{n % 400}"),
    )
)
def test_any_text_is_a_sane_number_or_refused(text: str) -> None:
    for command, flag, action in OPTIONS:
        _check(command, flag, action, text)


@pytest.mark.parametrize(("command", "flag", "action"), OPTIONS, ids=IDS)
def test_a_refused_value_is_one_line_and_nothing_runs(
    command: str, flag: str, action: argparse.Action, capsys: pytest.CaptureFixture[str]
) -> None:
    # In-process: the parser refuses before any handler, so nothing can start or be written.
    with pytest.raises(SystemExit) as stopped:
        main([*command.split(), flag, "1e300"])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert f"argument {flag}: " in err, err
