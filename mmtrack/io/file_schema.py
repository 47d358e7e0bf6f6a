"""The schema of mmtrack's own files, checked on every read before anything uses them.

A reference or run file someone shared may be damaged or hostile. Every dataset mmtrack
reads is checked here against what the schema declares: present, numeric (no text, no
complex numbers) or text where text belongs, shaped consistently with the sample count
``K`` (from ``t``) and the joint count ``n`` (from the joint names), finite where the
schema requires it; the attributes likewise (``dt`` a positive number the time stamps
agree with, windows two numbers, the limits positive, the joint names distinct strings).
A violation is an :class:`~mmtrack.errors.IOFailure` (exit 5) naming the dataset and what
is wrong, never a crash later or a report of nulls.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from mmtrack.config import from_dict
from mmtrack.errors import ConfigError, IOFailure
from mmtrack.model.robot import Limits

Dim = int | str  # a fixed size, or "K" (samples), "n" (joints), "x" (5 + 2n), "u" (2 + n)


@dataclass(frozen=True)
class Array:
    """What one dataset must be: its shape, its kind (numbers are finite), where +inf may be."""

    shape: tuple[Dim, ...]
    kind: str = "number"  # "number", "integer", "text"
    inf_allowed: bool = False  # +inf allowed (min_clearance while no obstacle is present)


K1, KN, K3 = Array(("K",)), Array(("K", "n")), Array(("K", 3))
REFERENCE: dict[str, Array] = {
    "t": K1,
    "s": K1,
    "base": K3,
    "v": K1,
    "omega": K1,
    "v_dot": K1,
    "omega_dot": K1,
    "q": KN,
    "qd": KN,
    "qdd": KN,
    "tau": KN,
    "ee": Array(("K", 7)),
    "wheel_speed": Array(("K", 2)),
    "gripper": Array(("K",), "integer"),
    "phase": Array(("K",), "integer"),
}
"""The ``reference/`` group."""

RUN: dict[str, Array] = {
    "t": K1,
    "state": Array(("K", "x")),
    "command": Array(("K", "u")),
    "base_twist_cmd": Array(("K", 2)),
    "wheel_speed_cmd": Array(("K", 2)),
    "joint_position_setpoint": KN,
    "joint_velocity_setpoint": KN,
    "torque_cmd": KN,
    "errors": Array(("K", 5)),
    "min_clearance": Array(("K",), inf_allowed=True),
    "true_part_error": K1,
    "controller_time": K1,
    "solve_time": K1,
    "iterations": Array(("K",), "integer"),
    "solver_ok": Array(("K",), "integer"),
    "solver_status": Array(("K",), "text"),
}
"""The ``run/`` group: every run file has these."""

RUN_OPTIONAL: dict[str, Array] = {
    "limit_usage": Array(("K", "m")),
    "ee_pose": Array(("K", 7)),
    "ee_error_world": K3,
    "ee_error_tool": K3,
    "ee_rotation_error_tool": K3,
    "base_error_track": K3,
}
"""The ``run/`` datasets added in 0.3 (older files lack them)."""

MIN_SAMPLES = 2


def sample_count(arrays: dict[str, np.ndarray]) -> int:
    """``K``: the sample count most datasets agree on (so the one that differs is named)."""
    lengths = Counter(a.shape[0] if a.ndim else -1 for a in arrays.values())
    return max(lengths, key=lambda length: (lengths[length], length))


def check_arrays(
    label: str,
    group: str,
    arrays: dict[str, np.ndarray],
    schema: dict[str, Array],
    dims: dict[str, int],
) -> None:
    """Check ``arrays`` (the datasets of ``group`` that ``schema`` names) against it."""
    for name, spec in schema.items():
        if name in arrays:
            _check(f"{label}: {group}/{name}", arrays[name], spec, dims)


def _check(where: str, value: np.ndarray, spec: Array, dims: dict[str, int]) -> None:
    expected = tuple(dims[d] if isinstance(d, str) else d for d in spec.shape)
    if value.shape != expected:
        names = "×".join(str(d) for d in spec.shape)
        raise IOFailure(f"{where}: shape {value.shape}, the schema says {names} = {expected}")
    kind = value.dtype.kind
    if spec.kind == "text":
        if kind not in "OSU":
            raise IOFailure(f"{where}: holds {value.dtype} where the schema says text")
        return
    if kind not in ("iub" if spec.kind == "integer" else "iubf"):
        wanted = "integers" if spec.kind == "integer" else "real numbers"
        raise IOFailure(f"{where}: holds {value.dtype} where the schema says {wanted}")
    if kind == "f":
        bad = np.isnan(value) | (np.isinf(value) & ~(spec.inf_allowed & (value > 0)))
        if bad.any():
            row = int(np.argwhere(bad)[0][0])
            raise IOFailure(f"{where}: row {row} is not finite")


def joint_names(label: str, raw: Any) -> tuple[str, ...]:
    """The joint names of a reference (the ``names`` attribute of ``reference/q``)."""
    try:
        names = json.loads(raw)
    except (TypeError, ValueError) as exc:
        raise IOFailure(f"{label}: reference/q names are not JSON ({exc})") from exc
    if (
        not isinstance(names, list)
        or not names
        or not all(isinstance(n, str) and n for n in names)
        or len(set(names)) != len(names)
    ):
        raise IOFailure(f"{label}: reference/q names must be distinct joint names (strings)")
    return tuple(names)


def check_timing(label: str, t: np.ndarray, dt: Any) -> float:
    """The sample period ``dt`` [s]: a positive number the time stamps ``t`` agree with."""
    if len(t) < MIN_SAMPLES:
        raise IOFailure(f"{label}: reference/t has {len(t)} samples (at least {MIN_SAMPLES})")
    period = _number(label, "reference dt", dt)
    if not period > 0.0:
        raise IOFailure(f"{label}: reference dt is {period}, a positive period [s] is needed")
    steps = np.diff(t)
    if not np.allclose(steps, period, rtol=1e-6, atol=1e-9):
        row = int(np.argmax(np.abs(steps - period))) + 1
        raise IOFailure(f"{label}: reference/t row {row} is not dt = {period} s after the last")
    return period


def window(label: str, name: str, raw: Any) -> tuple[float, float] | None:
    """A ``(t_start, t_end)`` attribute [s]; NaN for none."""
    w = np.asarray(raw)
    if w.shape != (2,) or w.dtype.kind not in "iuf":
        raise IOFailure(f"{label}: reference {name} must be two numbers [s], got shape {w.shape}")
    if np.isnan(w).all():
        return None
    if not np.isfinite(w).all() or w[0] > w[1]:
        raise IOFailure(f"{label}: reference {name} {w.tolist()} is not a time window [s]")
    return float(w[0]), float(w[1])


def check_codes(label: str, gripper: np.ndarray, phase: np.ndarray, phases: int) -> None:
    """The gripper is 0 or 1, the phase an index of a known phase."""
    if not np.isin(gripper, (0, 1)).all():
        raise IOFailure(f"{label}: reference/gripper holds values other than 0 and 1")
    if phase.size and (phase.min() < 0 or phase.max() >= phases):
        raise IOFailure(f"{label}: reference/phase holds an index outside 0..{phases - 1}")


def check_limits(label: str, limits: Any, joints: tuple[str, ...]) -> None:
    """The limits a run file records: a valid :class:`~mmtrack.model.robot.Limits`, one
    value per joint of ``joints`` (:meth:`~mmtrack.model.robot.Limits.check_arm`)."""
    if not isinstance(limits, dict) or not limits:
        raise IOFailure(f"{label}: the limits attribute is not a mapping of limits")
    try:
        from_dict(Limits, limits, "limits").check_arm(joints)
    except (ConfigError, ValueError) as exc:
        raise IOFailure(f"{label}: limits attribute: {exc}") from None


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _number(label: str, name: str, raw: Any) -> float:
    value = np.asarray(raw)
    if value.shape != () or value.dtype.kind not in "iuf" or not np.isfinite(value):
        raise IOFailure(f"{label}: {name} must be one finite number, got {value!r}"[:200])
    return float(value)


def check_events(label: str, meta: dict[str, Any]) -> None:
    """``events`` and ``collisions``: lists of records with a time ``t`` [s] (and an
    ``event`` name for events)."""
    for key in ("events", "collisions"):
        records = meta.get(key, [])
        if not isinstance(records, list) or not all(
            isinstance(r, dict) and _is_number(r.get("t")) for r in records
        ):
            raise IOFailure(f"{label}: the {key} attribute is not a list of timed records")
        if key == "events" and not all(isinstance(r.get("event"), str) for r in records):
            raise IOFailure(f"{label}: an entry of the events attribute has no event name")
