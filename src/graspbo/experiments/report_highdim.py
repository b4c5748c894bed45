"""The report's section on higher-dimensional grasp spaces (``graspbo experiment highdim``):
the values of the template's ``highdim*`` fragments."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from graspbo.experiments.markdown import fill, table, verdict_text

__all__ = ["highdim_values"]


def _cell(summary: dict[str, float]) -> str:
    return (
        f"{summary['final_median']:.3f} [{summary['final_mean']:.3f} ± {summary['final_sd']:.3f}]"
    )


_KERNEL = {"ard": "ARD", "isotropic": "isotropic"}


def _space(name: str, entry: dict[str, Any], trials: int, link: Callable[[str], str]) -> str:
    other = entry["other_kernel"]
    rows = []
    for o, r in entry["objects"].items():
        versus, kernels = r["bo_vs_random"], r["other_kernel_vs_bo"]
        rows.append(
            [
                o,
                _cell(r["random"]),
                _cell(r["bo"]),
                _cell(r[other]),
                _cell(r["bo_posterior_mean"]),
                f"{r['best_2d_map']:.3f}",
                verdict_text(versus),
                verdict_text(versus["final"]),
                verdict_text(kernels),
                verdict_text(kernels["final"]),
            ]
        )
    default, alternative = _KERNEL[entry["kernel"]], _KERNEL[other.removeprefix("bo_")]
    headers = [
        "object",
        "random",
        f"BO ({default}, the default)",
        f"BO, {alternative}",
        "BO, posterior-mean pick",
        "2-D map best",
        "BO vs random (area)",
        f"(trial {trials})",
        f"{alternative} vs {default} (area)",
        f"(trial {trials})",
    ]
    return fill(
        "highdim_space",
        {
            "title": name.upper(),
            "parameters": ", ".join(f"`{p}`" for p in entry["parameters"]),
            "trials": str(trials),
            "default": default,
            "alternative": alternative,
            "table": table(headers, rows),
            "figure": link(entry["figure"]),
        },
    )


def highdim_values(highdim: dict[str, Any], link: Callable[[str], str]) -> dict[str, str]:
    trials = int(highdim["trials"])
    return {
        "trials": str(trials),
        "seeds": str(highdim["seeds"]),
        "objects": ", ".join(highdim["objects"]),
        "command": highdim["command"],
        "spaces": "\n\n".join(
            _space(name, entry, trials, link) for name, entry in highdim["spaces"].items()
        ),
    }
