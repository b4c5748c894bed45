"""An optimiser's state on disk and as a table: save and load a study, export its trials.

A study file is JSON lines: a header (the space, strategy, seed, direction and settings),
then one line per trial in trial order (parameters, state, value, and the feasible flag or
the error). :func:`load_study` rebuilds the optimiser by telling it the trials again, so the
model, the best trial and the next proposal are those of the saved one; pending trials come
back pending, to be told. It is written whole or not at all (a full disk leaves the old
file).

:func:`trial_rows` is the trials as flat rows (``trial``, ``state``, ``value``, ``feasible``,
``error``, ``p_feasible``, one column per parameter); :func:`write_csv` writes them with the
standard library, :func:`trials_dataframe` gives a pandas DataFrame when pandas is installed.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from pathlib import Path
from typing import Any

from graspbo_common.bounded_file import read_bounded
from graspbo_common.errors import GraspboError
from graspbo_common.space import ParameterSpace
from graspbo_common.writable import write_atomically

from graspbo_optimizer.marginal_likelihood import HyperparameterBounds
from graspbo_optimizer.optimizer import BOConfig, Optimizer

__all__ = [
    "StudyError",
    "bo_config_from_dict",
    "load_study",
    "save_study",
    "trial_rows",
    "trials_dataframe",
    "write_csv",
]

FORMAT = "graspbo-study"
VERSION = 1
# A million trials at a few hundred bytes each; anything larger is not a study.
MAX_STUDY_BYTES = 1 << 28


class StudyError(GraspboError, ValueError):
    """A study file cannot be written or is not one."""


def bo_config_from_dict(data: dict[str, Any]) -> BOConfig:
    """A :class:`BOConfig` from its ``dataclasses.asdict`` (JSON's lists back to tuples)."""
    config = dict(data)
    config["bounds"] = HyperparameterBounds(
        **{k: tuple(v) for k, v in config.get("bounds", {}).items()}
    )
    for key in ("input_noise", "lengthscale_prior", "noise_prior"):
        if isinstance(config.get(key), list):
            config[key] = tuple(config[key])
    known = {f.name for f in dataclasses.fields(BOConfig)}
    unknown = sorted(set(config) - known)
    if unknown:
        raise StudyError(f"unknown optimiser settings {', '.join(unknown)}")
    return BOConfig(**config)


def save_study(optimizer: Optimizer, path: str | Path) -> Path:
    """Write ``optimizer``'s state to ``path`` (JSON lines, whole or not at all)."""
    path = Path(path)
    header = {
        "format": FORMAT,
        "version": VERSION,
        "space": optimizer.space.to_dict(),
        "strategy": optimizer.strategy,
        "seed": optimizer.seed,
        "direction": optimizer.direction,
        "bo_config": dataclasses.asdict(optimizer.config),
    }
    lines = [json.dumps(header)]
    for record in optimizer.trials:
        line: dict[str, Any] = {
            "trial": record.trial,
            "params": record.params,
            "state": record.state,
        }
        if record.state == "complete":
            line["value"] = record.value
            line["feasible"] = record.feasible
        elif record.state == "failed":
            line["error"] = record.error
        lines.append(json.dumps(line))
    failure = write_atomically(path, ("\n".join(lines) + "\n").encode())
    if failure is not None:
        raise StudyError(f"cannot write the study to {path}: {failure}")
    return path


def load_study(path: str | Path) -> Optimizer:
    """The optimiser saved in ``path`` by :func:`save_study`."""
    path = Path(path)
    raw = read_bounded(
        path, MAX_STUDY_BYTES, f"cannot read the study {path}:", "a study file", StudyError
    )
    try:
        lines = raw.decode().splitlines()
    except UnicodeDecodeError as exc:
        raise StudyError(f"cannot read the study {path}: {exc}") from None
    try:
        records = [json.loads(line) for line in lines if line.strip()]
    except json.JSONDecodeError as exc:
        raise StudyError(f"{path} is not a graspbo study: line {exc.lineno + 1}") from None
    if not records or not isinstance(records[0], dict) or records[0].get("format") != FORMAT:
        raise StudyError(f"{path} is not a graspbo study (no {FORMAT} header)")
    header = records[0]
    try:
        optimizer = Optimizer(
            ParameterSpace.from_dict(header["space"]),
            header["strategy"],
            header["seed"],
            bo_config_from_dict(header["bo_config"]),
            direction=header.get("direction", "maximize"),
        )
        for i, r in enumerate(records[1:], start=2):
            _replay(optimizer, r, f"{path}, line {i}")
    except (KeyError, TypeError) as exc:
        raise StudyError(f"{path} is not a graspbo study: {exc!r} missing or wrong") from None
    return optimizer


def _replay(optimizer: Optimizer, record: dict[str, Any], where: str) -> None:
    state = record["state"]
    if state == "complete":
        optimizer.add_trial(record["params"], record["value"], feasible=record["feasible"])
    elif state == "failed":
        optimizer.add_trial(record["params"], error=record.get("error") or "failed")
    elif state == "pending":
        optimizer.add_trial(record["params"])
    else:
        raise StudyError(f"{where}: unknown trial state {state!r}")


def trial_rows(optimizer: Optimizer) -> list[dict[str, Any]]:
    """One flat row per trial, in trial order."""
    rows = []
    for r in optimizer.trials:
        proposal = r.proposal
        p_feasible = None if proposal is None else proposal.p_feasible
        rows.append(
            {
                "trial": r.trial,
                "state": r.state,
                "value": r.value,
                "feasible": r.feasible if r.state == "complete" else None,
                "error": r.error,
                "p_feasible": p_feasible,
                **r.params,
            }
        )
    return rows


def write_csv(optimizer: Optimizer, path: str | Path | None = None) -> str:
    """The trials as CSV (empty cells for what a trial does not have); written to ``path``
    if given. Returns the text."""
    columns = ["trial", "state", "value", "feasible", "error", "p_feasible", *optimizer.space.names]
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in trial_rows(optimizer):
        writer.writerow({k: _cell(v) for k, v in row.items()})
    text = out.getvalue()
    if path is not None:
        failure = write_atomically(Path(path), text.encode())
        if failure is not None:
            raise StudyError(f"cannot write {path}: {failure}")
    return text


def _cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return value


def trials_dataframe(optimizer: Optimizer) -> Any:
    """The trials as a pandas DataFrame (pandas is not a dependency: :func:`write_csv`
    works without it)."""
    try:
        import pandas as pd  # type: ignore[import-untyped]
    except ImportError:
        raise StudyError(
            "trials_dataframe() needs pandas (pip install pandas); write_csv() does not"
        ) from None
    return pd.DataFrame(trial_rows(optimizer))
