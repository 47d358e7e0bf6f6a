"""PNG plots of a run and of a sweep (the only module that imports matplotlib;
``pip install 'mmtrack[plot]'``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mmtrack.errors import IOFailure, UsageError
from mmtrack.io.atomic import atomic_path, check_target
from mmtrack.model.state import StateLayout
from mmtrack.report.run import RunData
from mmtrack.report.statistics import limit_usage

PLOTS = ("top_view", "ee_error", "actuators", "controller_time", "joints")


FOOTPRINT_EVERY = 2.0  # s between footprints drawn on the top view


def _pyplot():  # type: ignore[no-untyped-def]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise UsageError("mmtrack report needs matplotlib: pip install 'mmtrack[plot]'") from exc
    return plt


def _shade_windows(ax, run: RunData) -> None:  # type: ignore[no-untyped-def]
    for window, label in (
        (run.reference.grasp_window, "grasp window"),
        (run.reference.place_window, "place window"),
    ):
        if window is not None:
            ax.axvspan(window[0], window[1], color="tab:green", alpha=0.15, label=label)


def _top_view(plt, run: RunData):  # type: ignore[no-untyped-def]
    ref, state = run.reference, run.data["state"]
    fig, ax = plt.subplots(figsize=(9, 7))
    ax.plot(ref.base[:, 0], ref.base[:, 1], "--", color="gray", label="base reference")
    ax.plot(state[:, 0], state[:, 1], color="tab:blue", label="base (simulated)")
    ax.plot(ref.ee[:, 0], ref.ee[:, 1], ":", color="tab:orange", label="end-effector reference")
    footprint = run.meta.get("footprint_m") or []  # base length, width [m]; older files: none
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * 0.5 * np.array(footprint)
    step = max(1, round(FOOTPRINT_EVERY / ref.dt)) if len(footprint) == 2 else len(state)
    for k in range(0, len(state), step):
        c, s = np.cos(state[k, 2]), np.sin(state[k, 2])
        pts = corners @ np.array([[c, s], [-s, c]]) + state[k, :2]
        ax.plot(pts[:, 0], pts[:, 1], color="tab:blue", alpha=0.35, lw=1)
    if ref.grasp_window is not None:
        k = int(np.searchsorted(ref.t, np.mean(ref.grasp_window)))
        ax.plot(*ref.ee[k, :2], "s", color="tab:red", ms=10, label="part (grasp)")
    if ref.place_window is not None:
        k = int(np.searchsorted(ref.t, np.mean(ref.place_window)))
        ax.plot(*ref.ee[k, :2], "D", color="tab:purple", ms=9, label="place pose")
    ax.set(title="Top view: base path and footprint every 2 s", xlabel="x [m]", ylabel="y [m]")
    ax.axis("equal")
    ax.legend(loc="best")
    return fig


def _ee_error(plt, run: RunData):  # type: ignore[no-untyped-def]
    t, e = run.data["t"], run.data["errors"]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    _shade_windows(ax, run)
    ax.plot(t, 1e3 * e[:, 0], color="tab:blue", label="EE position error")
    ax.set(title="End-effector tracking error", xlabel="time [s]", ylabel="position error [mm]")
    twin = ax.twinx()
    twin.plot(t, np.degrees(e[:, 1]), color="tab:orange", alpha=0.7, label="EE orientation error")
    twin.set_ylabel("orientation error [deg]")
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="upper right")
    return fig


def _actuators(plt, run: RunData):  # type: ignore[no-untyped-def]
    t, d, lim = run.data["t"], run.data, run.meta["limits"]
    joints = run.joints
    series = [
        ("base v [m/s]", d["state"][:, 3], lim["base_v"]),
        ("base ω [rad/s]", d["state"][:, 4], lim["base_omega"]),
        ("base dv/dt [m/s²]", d["command"][:, 0], lim["base_v_dot"]),
        ("base dω/dt [rad/s²]", d["command"][:, 1], lim["base_omega_dot"]),
    ]
    series += [
        (f"τ {j} [N m]", d["command"][:, 2 + k], lim["joint_torque"][k])
        for k, j in enumerate(joints)
    ]
    cols = 2
    rows = int(np.ceil(len(series) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(12, 2.2 * rows), sharex=True)
    for ax, (label, values, limit) in zip(axes.ravel(), series, strict=False):
        ax.plot(t, values, color="tab:blue", lw=1, label="command")
        ax.axhline(limit, color="tab:red", ls="--", lw=1, label="limit")
        ax.axhline(-limit, color="tab:red", ls="--", lw=1)
        ax.set_ylabel(label, fontsize=8)
    for ax in axes.ravel()[len(series) :]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes.ravel()[0].legend(loc="upper right", fontsize=8)
    peak = max(float(u.max()) for u in limit_usage(run).values())
    fig.suptitle(f"Actuator commands vs limits (peak usage {100 * peak:.1f} %)")
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.07, hspace=0.3, wspace=0.22)
    return fig


def _controller_time(plt, run: RunData):  # type: ignore[no-untyped-def]
    ms = 1e3 * run.data["controller_time"]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.hist(ms, bins=60, color="tab:blue", alpha=0.8)
    for value, label, color in (
        (np.median(ms), "median", "tab:green"),
        (np.percentile(ms, 95), "p95", "tab:orange"),
    ):
        ax.axvline(value, color=color, ls="--", label=f"{label} {value:.3f} ms")
    ax.set(title="Controller time per step", xlabel="time per step [ms]", ylabel="steps")
    ax.set_yscale("log")
    ax.legend()
    return fig


def _joints(plt, run: RunData):  # type: ignore[no-untyped-def]
    n = len(run.joints)
    t, q = run.data["t"], run.data["state"][:, StateLayout(n).q]
    fig, axes = plt.subplots(
        int(np.ceil(n / 2)), 2, figsize=(12, 2.4 * np.ceil(n / 2)), sharex=True
    )
    for k, ax in enumerate(axes.ravel()):
        if k >= n:
            ax.set_visible(False)
            continue
        _shade_windows(ax, run)
        ax.plot(t, run.reference.q[:, k], "--", color="gray", label="reference")
        ax.plot(t, q[:, k], color="tab:blue", lw=1, label="simulated")
        ax.set_ylabel(f"{run.joints[k]} [rad]", fontsize=8)
    axes.ravel()[0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Arm joints vs reference")
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.07, hspace=0.3, wspace=0.22)
    return fig


def write_report(run: RunData, folder: Path, overwrite: bool = False) -> list[Path]:
    """Write the PNG plots of ``run`` into ``folder`` (created if missing, its parent not)."""
    plt = _pyplot()
    if not folder.parent.is_dir():
        raise IOFailure(f"{folder.parent}: no such folder")
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise IOFailure(f"{folder}: cannot create folder ({exc.strerror})") from exc
    targets = [folder / f"{name}.png" for name in PLOTS]
    for target in targets:
        check_target(target, overwrite)
    makers = (_top_view, _ee_error, _actuators, _controller_time, _joints)
    for target, make in zip(targets, makers, strict=True):
        fig = make(plt, run)
        with atomic_path(target, overwrite) as tmp:
            fig.savefig(tmp, dpi=100, format="png")
        plt.close(fig)
    return targets


def write_sweep_figure(
    groups: list[dict[str, Any]], rows: list[dict[str, Any]], path: Path, overwrite: bool
) -> None:
    """One PNG: the CDF of the grasp error per group (left) and each group's success rate
    with its 95 % Wilson interval (right)."""
    plt = _pyplot()
    check_target(path, overwrite)
    fig, (cdf, rates) = plt.subplots(1, 2, figsize=(13, max(4.0, 0.5 * len(groups) + 2)))
    keys = ("plan", "scenario", "controller", "setting")
    labels = [" · ".join(str(g[k]) for k in keys if g[k]) for g in groups]
    for group, label in zip(groups, labels):
        errors = np.sort(
            [
                r["grasp_error_mm"]
                for r in rows
                if all(r[k] == group[k] for k in keys) and np.isfinite(r["grasp_error_mm"])
            ]
        )
        if errors.size:
            cdf.step(errors, np.arange(1, errors.size + 1) / errors.size, where="post", label=label)
    cdf.set_xlabel("grasp error to the true part, max over the window [mm]")
    cdf.set_ylabel("fraction of seeds")
    cdf.grid(alpha=0.3)
    if any(cdf.get_lines()):
        cdf.legend(fontsize=7)
    y = np.arange(len(groups))
    rate = np.array([100 * g["success_rate"] for g in groups])
    low = np.array([100 * g["interval_95"][0] for g in groups])
    high = np.array([100 * g["interval_95"][1] for g in groups])
    rates.errorbar(rate, y, xerr=[rate - low, high - rate], fmt="o", capsize=4)
    rates.set_yticks(
        y, [f"{label} (n = {g['cases']})" for label, g in zip(labels, groups)], fontsize=7
    )
    rates.invert_yaxis()  # the groups top-down, as the table lists them
    rates.set_xlim(-2, 102)
    rates.set_xlabel("success rate [%] with its 95 % Wilson interval")
    rates.grid(alpha=0.3)
    fig.tight_layout()
    with atomic_path(path, overwrite) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
