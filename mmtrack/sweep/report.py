"""What a sweep says: per group (plan × scenario × controller × setting) how often the
motion succeeds, with a 95 % Wilson interval, and how bad the tail is.

A case succeeds when it ran (``status`` ok), nothing collided, the grasp succeeded (plans
with a grasp), no controlled stop was needed and no hardware limit was exceeded.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from typing import Any

import numpy as np

Z_95 = 1.959963984540054  # the normal quantile of a two-sided 95 % interval
TAILS = ("grasp_error_mm", "ee_rms_mm")
GROUP = ("plan", "scenario", "controller", "setting")


def wilson(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (``(0, 1)`` for ``n = 0``)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)  # exact ends, not rounded ones
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def _tail(values: list[float]) -> dict[str, float | None]:
    finite = np.array([v for v in values if v is not None and math.isfinite(v)])
    if not finite.size:
        return dict.fromkeys(("p50", "p95", "p99", "max"))
    p50, p95, p99 = np.percentile(finite, [50, 95, 99])
    return {"p50": float(p50), "p95": float(p95), "p99": float(p99), "max": float(finite.max())}


def _rate(rows: list[dict[str, Any]], column: str) -> float:
    ran = [r for r in rows if r["status"] == "ok"]
    return sum(1 for r in ran if (r[column] or 0) > 0) / len(ran) if ran else math.nan


def group_report(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One entry per group, in the order the groups first appear."""
    groups: dict[tuple[str, ...], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[tuple(row[k] for k in GROUP)].append(row)
    report = []
    for key, members in groups.items():
        n, ok = len(members), sum(1 for r in members if r["success"])
        low, high = wilson(ok, n)
        stopped = sum(1 for r in members if r["status"] == "ok" and _finite(r["controlled_stop_s"]))
        entry: dict[str, Any] = dict(zip(GROUP, key))
        entry.update(
            cases=n,
            successes=ok,
            success_rate=ok / n,
            interval_95=(low, high),
            statuses=dict(Counter(r["status"] for r in members)),
            collision_rate=_rate(members, "collisions"),
            violation_rate=_rate(members, "violations"),
            stop_rate=stopped / n,
            failures=_failures(members),
            **{column: _tail([r[column] for r in members]) for column in TAILS},
        )
        report.append(entry)
    return report


def _finite(value: float | None) -> bool:
    return value is not None and math.isfinite(value)


def _failures(rows: list[dict[str, Any]]) -> dict[str, list[int]]:
    """The seeds of the failed cases, by cause."""
    causes: dict[str, list[int]] = defaultdict(list)
    for r in rows:
        if r["success"]:
            continue
        if r["status"] != "ok":
            cause = r["status"]
        elif (r["collisions"] or 0) > 0:
            cause = "collision"
        elif _finite(r["controlled_stop_s"]):
            cause = "controlled_stop"
        elif (r["violations"] or 0) > 0:
            cause = "limit_exceeded"
        else:
            cause = "grasp_missed"
        causes[cause].append(int(r["seed"]))
    return dict(causes)
