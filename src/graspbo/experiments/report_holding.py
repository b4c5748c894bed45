"""The report's section on holding (``graspbo experiment holding``): the values of the
template's ``holding`` fragment."""

from __future__ import annotations

from typing import Any

from graspbo.experiments.markdown import table

__all__ = ["holding_values"]


def _auc(value: float | None) -> str:
    return "–" if value is None else f"{value:.2f}"


def _peak(peak: dict[str, float]) -> str:
    return (
        f"{peak['max']:.3f}, {100 * peak['within_5_fraction']:.1f} %, "
        f"{peak['neighbour_median_share']:.2f}"
    )


def holding_values(record: dict[str, Any]) -> dict[str, str]:
    rows = []
    for name, r in record["objects"].items():
        auc = r["auc"]
        rows.append(
            [
                name,
                f"{100 * r['held_fraction']:.0f} %",
                f"{r['failed']}/{r['grasps']}",
                _auc(auc["kinematic"]),
                _auc(auc["robust"]),
                _auc(auc["dynamic"]),
                _peak(r["peak"]["kinematic"]),
                _peak(r["peak"]["dynamic"]),
            ]
        )
    headers = [
        "object",
        "held",
        "failed",
        "AUC kinematic",
        "AUC robust",
        "AUC dynamic",
        "kinematic Q*, within 5 %, neighbours",
        "dynamic Q*, within 5 %, neighbours",
    ]
    return {
        "grid": str(record["grid"]),
        "executions": str(record["robust_executions"]),
        "command": record["command"],
        "table": table(headers, rows),
    }
