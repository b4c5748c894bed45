"""``--config FILE.toml``: a command's options in a file, the command line overriding it.

A config file holds ``option = value`` pairs, named as the options are without their dashes
(``max_trials = 60`` or ``max-trials = 60``): strings, numbers, booleans (a flag: ``true`` sets
it, ``false`` leaves it off) and lists (an option given several times, e.g. ``set``). Each value
is turned into the option as it would be typed and checked by the option's own converter, so
a bad value is the same error as on the command line, naming the file and the key; a key that
is no option of the command is refused. An option on the command line replaces the file's
(a repeatable one too: the command line's list, not both).

:func:`config_text` writes the options a run was started with back as such a file
(``runs/<id>/config.toml``), which ``--config`` takes to repeat the run.
"""

from __future__ import annotations

import argparse
import json
import math
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from graspbo_common.bounded_file import read_bounded
from graspbo_common.errors import GraspboError

__all__ = ["ConfigError", "config_arguments", "config_text"]

MAX_CONFIG_BYTES = 1 << 20
NOT_IN_CONFIG = frozenset({"config", "help", "resume", "run_id", "handler", "command"})


class ConfigError(GraspboError, ValueError):
    """A config file that cannot be read, or a key or value in it that is wrong."""


def _options(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    """The parser's options by destination (positional arguments are not configurable)."""
    return {a.dest: a for a in parser._actions if a.option_strings and a.dest not in NOT_IN_CONFIG}


def _read(path: Path) -> dict[str, Any]:
    raw = read_bounded(path, MAX_CONFIG_BYTES, f"--config {path}", "a TOML file", ConfigError)
    try:
        return tomllib.loads(raw.decode())
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"--config {path}: not valid TOML ({exc})") from None


def _text(value: Any) -> str:
    if isinstance(value, bool) or not isinstance(value, str | int | float):
        raise TypeError
    return value if isinstance(value, str) else repr(value)


def _tokens(path: Path, key: str, action: argparse.Action, value: Any) -> list[str]:
    """``value`` as the option would be typed, checked by the option's own converter."""
    flag = next((s for s in action.option_strings if s.startswith("--")), action.option_strings[0])
    where = f"--config {path}: {key}"
    if action.nargs == 0:  # a flag
        if not isinstance(value, bool):
            raise ConfigError(f"{where} = {value!r}: expected true or false (a flag)")
        return [flag] if value else []
    values = value if isinstance(action, argparse._AppendAction) else [value]
    if not isinstance(values, list):
        values = [values]
    out: list[str] = []
    for v in values:
        try:
            text = _text(v)
        except TypeError:
            raise ConfigError(f"{where} = {v!r}: expected a string or a number") from None
        try:
            checked = action.type(text) if callable(action.type) else text
        except (argparse.ArgumentTypeError, ValueError, TypeError) as exc:
            raise ConfigError(f"{where} = {v!r}: {exc}") from None
        if action.choices is not None and checked not in action.choices:
            choices = ", ".join(map(str, action.choices))
            raise ConfigError(f"{where} = {v!r}: expected one of {choices}")
        out += [flag, text]
    return out


def _flags(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {flag: a for a in _options(parser).values() for flag in a.option_strings}


def config_arguments(
    parser: argparse.ArgumentParser, path: Path, given: Sequence[str]
) -> list[str]:
    """The file's options as command-line tokens, leaving out those ``given`` sets."""
    options, flags = _options(parser), _flags(parser)
    on_line = {flags[t.split("=", 1)[0]].dest for t in given if t.split("=", 1)[0] in flags}
    out: list[str] = []
    for raw_key, value in _read(path).items():
        key = raw_key.replace("-", "_")
        action = options.get(key)
        if action is None:
            raise ConfigError(
                f"--config {path}: unknown key {raw_key!r}: not an option of this command"
            )
        if key not in on_line:
            out += _tokens(path, raw_key, action, value)
    return out


def config_text(parser: argparse.ArgumentParser, tokens: Sequence[str]) -> str:
    """The options in ``tokens`` (as typed, after the command's name) as a config file:
    what ``--config`` reads back to the same options."""
    flags = _flags(parser)
    values: dict[str, Any] = {}
    i = 0
    while i < len(tokens):
        flag, has_value, inline = tokens[i].partition("=")
        action = flags.get(flag)
        i += 1
        if action is None:
            continue  # a positional, --config itself, --resume, --run-id
        if action.nargs == 0:
            values[action.dest] = True
            continue
        if has_value:
            value = inline
        elif i < len(tokens):
            value, i = tokens[i], i + 1
        else:
            break
        shown = _scalar(value)
        if isinstance(action, argparse._AppendAction):
            values.setdefault(action.dest, []).append(shown)
        else:
            values[action.dest] = shown
    lines = ["# The options this run was started with: graspbo ... --config this-file"]
    for dest, value in sorted(values.items()):
        shown = (
            "true"
            if value is True
            else ("[" + ", ".join(value) + "]" if isinstance(value, list) else value)
        )
        lines.append(f"{dest} = {shown}")
    return "\n".join(lines) + "\n"


def _scalar(text: str) -> str:
    """A typed value as TOML: a number stays a number, anything else is a string."""
    try:
        number = float(text)
    except ValueError:
        return json.dumps(text)
    if math.isfinite(number) and text.strip() == text and text.lower() not in ("inf", "nan"):
        try:
            tomllib.loads(f"x = {text}")
            return text
        except tomllib.TOMLDecodeError:
            pass
    return json.dumps(text)
