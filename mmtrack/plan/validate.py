"""Validation of a parsed plan against a robot: from :class:`RawPlan` to :class:`Plan`.

Every rejection names the file, the row and the column, and the offending value.
"""

from __future__ import annotations

import math

import numpy as np

from mmtrack.config import ConfigModel
from mmtrack.errors import InputError
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import PLAN_PHASES, Plan
from mmtrack.plan.files import RawPlan
from mmtrack.plan.scene import MAX_MAGNITUDE, in_range, part, stations


class ImportConfig(ConfigModel):
    """Tolerances of plan validation.

    Attributes
    ----------
    lateral_tolerance : float
        Largest sideways base displacement between two rows, as a fraction of
        the displacement (0.05 ≈ 3° off the heading), beyond ``lateral_slack``.
    lateral_slack : float
        Sideways displacement always accepted between two rows [m].
    max_heading_step : float
        Largest heading change between two rows after unwrapping [rad].
    grasp_tolerance : float
        End-effector distance to the part that still counts as "on the part" [m]
        when the grasp window is derived from the gripper column.
    """

    lateral_tolerance: float = 0.05
    lateral_slack: float = 1e-3
    max_heading_step: float = math.pi / 2
    grasp_tolerance: float = 2e-3


BASE_COLUMNS = ("x", "y", "theta")


def _where(raw: RawPlan, row: int, column: str | None = None) -> str:
    label = raw.row_labels[row] if row < len(raw.row_labels) else f"row {row}"
    return f"{raw.source}: {label}" + (f", column '{column}'" if column else "")


def _numeric(raw: RawPlan, name: str) -> np.ndarray:
    out = np.empty(len(raw.columns[name]))
    for i, value in enumerate(raw.columns[name]):
        try:
            if isinstance(value, bool):
                raise TypeError
            out[i] = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{_where(raw, i, name)}: not a number: {value!r}") from None
        if not in_range(out[i]):
            raise InputError(
                f"{_where(raw, i, name)}: value {out[i]:.6g} is not a finite number "
                f"within ±{MAX_MAGNITUDE:g}"
            )
    return out


def _joint_columns(raw: RawPlan, robot: RobotModel) -> list[str]:
    names = list(robot.joint_names)
    declared = raw.metadata.get("joint_names")
    if declared is not None and (
        not isinstance(declared, list) or sorted(map(str, declared)) != sorted(names)
    ):
        raise InputError(
            f"{raw.source}: joint_names {declared!r} are not the arm joints of {robot.name} "
            f"({', '.join(names)})"
        )
    generic = [f"q{j + 1}" for j in range(robot.n_arm)]
    given = set(raw.columns) - {"t", "gripper", "phase", *BASE_COLUMNS}
    for required in (*BASE_COLUMNS, "gripper"):
        if required not in raw.columns:
            raise InputError(f"{raw.source}: missing column '{required}'")
    if given & set(generic) and given & set(names):
        raise InputError(f"{raw.source}: mix of URDF joint names and q1..q{robot.n_arm}")
    use = generic if given & set(generic) else names
    unknown = sorted(given - set(use))
    if unknown:
        raise InputError(
            f"{raw.source}: unknown column '{unknown[0]}' (arm joints of {robot.name}: "
            f"{', '.join(names)} or {generic[0]}..{generic[-1]})"
        )
    missing = [n for n in use if n not in given]
    if missing:
        raise InputError(f"{raw.source}: missing joint column '{missing[0]}'")
    return use


def _unwrap_heading(raw: RawPlan, theta: np.ndarray, cfg: ImportConfig) -> np.ndarray:
    step = np.angle(np.exp(1j * np.diff(theta)))  # wrapped to (-π, π]
    big = np.flatnonzero(np.abs(step) > cfg.max_heading_step)
    if big.size:
        i = int(big[0]) + 1
        raise InputError(
            f"{_where(raw, i, 'theta')}: heading jumps by {math.degrees(step[i - 1]):.1f}° "
            f"from the previous row (max {math.degrees(cfg.max_heading_step):.0f}°)"
        )
    return np.concatenate(([theta[0]], theta[0] + np.cumsum(step)))


def _check_unicycle(raw: RawPlan, base: np.ndarray, reverse: bool, cfg: ImportConfig) -> None:
    d = np.diff(base[:, :2], axis=0)
    mid = base[:-1, 2] + 0.5 * np.diff(base[:, 2])  # chord of an arc points along mid-heading
    c, s = np.cos(mid), np.sin(mid)
    longitudinal = c * d[:, 0] + s * d[:, 1]
    lateral = -s * d[:, 0] + c * d[:, 1]
    length = np.hypot(d[:, 0], d[:, 1])
    bad = np.flatnonzero(np.abs(lateral) > cfg.lateral_tolerance * length + cfg.lateral_slack)
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{_where(raw, i + 1)}: base moves {abs(lateral[i]) * 1000:.1f} mm sideways "
            f"against its heading from the previous row: not admissible for a unicycle "
            "(heading must follow the path tangent)"
        )
    if not reverse:
        back = np.flatnonzero(longitudinal < -cfg.lateral_slack)
        if back.size:
            i = int(back[0])
            raise InputError(
                f"{_where(raw, i + 1)}: base moves backwards ({longitudinal[i]:.3f} m); "
                "set allow_reverse: true in the plan if that is intended"
            )


def _gripper_events(raw: RawPlan, gripper: np.ndarray) -> tuple[int | None, int | None]:
    """The rows where the gripper closes and opens (one pick per plan, opened after closed)."""
    if gripper[0] == 1:
        raise InputError(
            f"{_where(raw, 0, 'gripper')}: gripper already closed at the first row: "
            "the grasp window lies outside the plan"
        )
    closes = np.flatnonzero(np.diff(gripper) == 1) + 1
    opens = np.flatnonzero(np.diff(gripper) == -1) + 1
    if closes.size > 1:
        raise InputError(
            f"{_where(raw, int(closes[1]), 'gripper')}: the gripper closes a second time "
            "(one pick per plan)"
        )
    if opens.size and (not closes.size or opens[0] < closes[0]):
        raise InputError(f"{_where(raw, int(opens[0]), 'gripper')}: opens before it closed")
    return (int(closes[0]) if closes.size else None), (int(opens[0]) if opens.size else None)


def _still_rows(ee: np.ndarray, row: int, tolerance: float, forward: bool) -> tuple[int, int]:
    """The rows around ``row`` (after it too if ``forward``) where the end effector stays
    within ``tolerance`` [m] of where it is at ``row``."""
    lo = hi = row
    while forward and hi + 1 < len(ee) and np.linalg.norm(ee[hi + 1] - ee[row]) <= tolerance:
        hi += 1
    while lo > 0 and np.linalg.norm(ee[lo - 1] - ee[row]) <= tolerance:
        lo -= 1
    return lo, hi


def _phase_rows(raw: RawPlan, phase: list[str], name: str) -> tuple[int, int] | None:
    """First and last row of phase ``name`` (contiguous), None if absent."""
    rows = [i for i, p in enumerate(phase) if p == name]
    if not rows:
        return None
    if rows[-1] - rows[0] + 1 != len(rows):
        raise InputError(f"{_where(raw, rows[0], 'phase')}: the '{name}' rows are not contiguous")
    return rows[0], rows[-1]


def _declared_grasp_window(raw: RawPlan, close: int, n_rows: int) -> tuple[int, int] | None:
    """The plan's own ``grasp_window`` metadata, checked against the closing row."""
    window = raw.metadata.get("grasp_window")
    if window is None:
        return None
    if (
        not isinstance(window, list)
        or len(window) != 2
        or not all(isinstance(w, int) and not isinstance(w, bool) for w in window)
    ):
        raise InputError(f"{raw.source}: grasp_window must be [first_row, last_row]")
    if not 0 <= window[0] <= close <= window[1] < n_rows:
        raise InputError(
            f"{raw.source}: grasp_window {window} is outside the plan (rows 0..{n_rows - 1}) "
            f"or does not contain the closing row {close}"
        )
    return window[0], window[1]


def _windows(
    raw: RawPlan, gripper: np.ndarray, ee: np.ndarray, phase: list[str] | None, cfg: ImportConfig
) -> tuple[tuple[int, int] | None, tuple[int, int] | None]:
    """The grasp and place windows (rows): the phases if given, else where the end effector
    stays on the part around the closing and opening rows; a declared window wins."""
    close, open_ = _gripper_events(raw, gripper)
    grasp = place = None
    if close is not None:
        grasp = (
            _phase_rows(raw, phase, "grasp")
            if phase
            else _still_rows(ee, close, cfg.grasp_tolerance, forward=True)
        )
        if grasp is None or not grasp[0] <= close <= grasp[1]:
            raise InputError(
                f"{_where(raw, close, 'phase')}: the gripper closes outside the 'grasp' rows"
            )
        grasp = _declared_grasp_window(raw, close, len(gripper)) or grasp
    if open_ is not None:
        place = (
            _phase_rows(raw, phase, "place")
            if phase
            else _still_rows(ee, open_ - 1, cfg.grasp_tolerance, forward=False)
        )
    return grasp, place


def _phases(n: int, grasp: tuple[int, int] | None, place: tuple[int, int] | None) -> list[str]:
    out = ["approach"] * n
    if grasp:
        out[grasp[0] : grasp[1] + 1] = ["grasp"] * (grasp[1] - grasp[0] + 1)
        out[grasp[1] + 1 :] = ["transport"] * (n - grasp[1] - 1)
    if place:
        out[place[0] : place[1] + 1] = ["place"] * (place[1] - place[0] + 1)
        out[place[1] + 1 :] = ["retreat"] * (n - place[1] - 1)
    return out


def _times(raw: RawPlan) -> np.ndarray | None:
    """The optional planner times, strictly increasing."""
    if "t" not in raw.columns:
        return None
    t = _numeric(raw, "t")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise InputError(f"{_where(raw, i, 't')}: time {t[i]} not after previous {t[i - 1]}")
    return t


def _gripper(raw: RawPlan) -> np.ndarray:
    values = _numeric(raw, "gripper")
    bad = np.flatnonzero((values != 0) & (values != 1))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"{_where(raw, i, 'gripper')}: {raw.columns['gripper'][i]!r} is not 0 or 1"
        )
    return values.astype(np.int8)


def _check_joints(raw: RawPlan, robot: RobotModel, q: np.ndarray, joint_cols: list[str]) -> None:
    for j, name in enumerate(joint_cols):
        outside = np.flatnonzero((q[:, j] < robot.q_lower[j]) | (q[:, j] > robot.q_upper[j]))
        if outside.size:
            i = int(outside[0])
            raise InputError(
                f"{_where(raw, i, name)}: {q[i, j]:.4f} rad outside the joint limits "
                f"[{robot.q_lower[j]:.4f}, {robot.q_upper[j]:.4f}]"
            )


def _check_motion(raw: RawPlan, base: np.ndarray, q: np.ndarray) -> None:
    motion = np.abs(np.diff(np.column_stack((base, q)), axis=0)).max(axis=1)
    dup = np.flatnonzero(motion < 1e-9)
    if dup.size:
        i = int(dup[0]) + 1
        raise InputError(
            f"{_where(raw, i)}: duplicate of the previous point (no motion): merge them"
        )


def _phase_column(raw: RawPlan) -> list[str] | None:
    if "phase" not in raw.columns:
        return None
    phase = [str(p) for p in raw.columns["phase"]]
    for i, p in enumerate(phase):
        if p not in PLAN_PHASES:
            raise InputError(
                f"{_where(raw, i, 'phase')}: unknown phase {p!r} (one of {', '.join(PLAN_PHASES)})"
            )
    return phase


def build_plan(raw: RawPlan, robot: RobotModel, cfg: ImportConfig | None = None) -> Plan:
    """Validate ``raw`` against ``robot`` and return the :class:`Plan`.

    Raises
    ------
    InputError
        With file, row, column and value of the first problem found.
    """
    cfg = cfg or ImportConfig()
    joint_cols = _joint_columns(raw, robot)
    n = len(raw.row_labels)
    if n < 2:
        raise InputError(f"{raw.source}: a plan needs at least 2 points, got {n}")
    x, y, theta = (_numeric(raw, c) for c in BASE_COLUMNS)
    q = np.column_stack([_numeric(raw, c) for c in joint_cols])
    t = _times(raw)
    gripper = _gripper(raw)
    _check_joints(raw, robot, q, joint_cols)
    base = np.column_stack((x, y, _unwrap_heading(raw, theta, cfg)))
    _check_motion(raw, base, q)
    allow_reverse = raw.metadata.get("allow_reverse", False)
    if not isinstance(allow_reverse, bool):
        raise InputError(f"{raw.source}: allow_reverse must be true or false")
    _check_unicycle(raw, base, allow_reverse, cfg)
    phase = _phase_column(raw)
    ee_poses = [robot.ee_pose(base[i], q[i]) for i in range(n)]
    grasp, place = _windows(raw, gripper, np.array([m.translation for m in ee_poses]), phase, cfg)
    closes = np.flatnonzero(np.diff(gripper) == 1) + 1
    closing_pose = ee_poses[int(closes[0])] if grasp is not None else None
    return Plan(
        base=base,
        q=q,
        gripper=gripper,
        joint_names=robot.joint_names,
        phase=tuple(phase if phase is not None else _phases(n, grasp, place)),
        t=t,
        grasp_window=grasp,
        place_window=place,
        part=part(raw, closing_pose),
        stations=stations(raw),
        allow_reverse=allow_reverse,
        notes=str(raw.metadata.get("notes", "") or ""),
        source=raw.source,
        row_labels=tuple(raw.row_labels),
    )
