"""Plots of a run (PNG, SVG or PDF) and of a sweep (the only module that imports matplotlib;
``pip install 'mmtrack[plot]'``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mmtrack.choices import FIGURE_FORMATS
from mmtrack.errors import IOFailure, UsageError
from mmtrack.io.atomic import atomic_path, check_target
from mmtrack.model.collision import Obstacle
from mmtrack.model.state import StateLayout
from mmtrack.model.trajectory import PHASES
from mmtrack.report.rosbag import run_obstacles
from mmtrack.report.run import RunData, station_box
from mmtrack.report.statistics import limit_usage
from mmtrack.sim.goal import REACHED

PLOTS = (
    "top_view",
    "ee_error",
    "actuators",
    "controller_time",
    "joints",
    "clearance",
    "signed_errors",
)
PHASE_COLORS = {
    "grasp": "tab:green",
    "place": "tab:purple",
    "settle": "tab:gray",
    "tail": "tab:orange",
}


FOOTPRINT_EVERY = 2.0  # s between footprints drawn on the top view


def _pyplot():  # type: ignore[no-untyped-def]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise UsageError("mmtrack report needs matplotlib: pip install 'mmtrack[plot]'") from exc
    return plt


def _phases(ax, run: RunData, labels: bool = True) -> None:  # type: ignore[no-untyped-def]
    """The reference's phases along the time axis: bands (grasp, place, settle, tail coloured) and
    their names at the top."""
    ref = run.reference
    change = np.flatnonzero(np.diff(ref.phase)) + 1
    starts, ends = np.r_[0, change], np.r_[change, len(ref.t)]
    for k, (a, b) in enumerate(zip(starts, ends)):
        name = PHASES[int(ref.phase[a])]
        t0, t1 = ref.t[a], ref.t[min(b, len(ref.t) - 1)]
        color = PHASE_COLORS.get(name, "tab:blue" if k % 2 else "white")
        ax.axvspan(t0, t1, color=color, alpha=0.12, lw=0)
        if labels:
            ax.text((t0 + t1) / 2, 1.0, name, transform=ax.get_xaxis_transform(),
                    ha="center", va="bottom", fontsize=7, color="dimgray", clip_on=False)  # fmt: skip


def _top_view(plt, run: RunData):  # type: ignore[no-untyped-def]
    ref, state = run.reference, run.data["state"]
    fig, ax = plt.subplots(figsize=(9, 7))
    ax.plot(ref.base[:, 0], ref.base[:, 1], "--", color="gray", label="base reference")
    replans = [e for e in run.events if e["event"] == "replan" and e.get("old_path_xy")]
    for k, event in enumerate(replans):  # the path as planned where a replan left it
        old = np.asarray(event["old_path_xy"])
        label = "base path before the replan" if k == 0 else None
        ax.plot(old[:, 0], old[:, 1], ":", color="black", lw=1, label=label)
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
    for k, station in enumerate((run.meta.get("scene") or {}).get("stations", [])):
        _, size = station_box(station)
        corners = (
            np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * 0.5 * np.asarray(size[:2])
        )
        c, s = np.cos(station["rpy"][2]), np.sin(station["rpy"][2])
        outline = corners @ np.array([[c, s], [-s, c]]) + np.asarray(station["position"][:2])
        ax.fill(*outline.T, color="tab:gray", alpha=0.25, label="stations" if k == 0 else None)
    _draw_obstacles(ax, run)
    ax.set(title="Top view: base path and footprint every 2 s", xlabel="x [m]", ylabel="y [m]")
    ax.axis("equal")
    ax.legend(loc="best")
    return fig


def _obstacle_outline(obstacle: Obstacle, centre: np.ndarray) -> np.ndarray:
    """The obstacle's outline seen from above (points, (n, 2)) with its centre at ``centre``."""
    if obstacle.shape == "box":
        c, s = np.cos(obstacle.yaw), np.sin(obstacle.yaw)
        half = 0.5 * np.asarray(obstacle.size[:2])
        corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]) * half
        return corners @ np.array([[c, s], [-s, c]]) + centre
    angle = np.linspace(0, 2 * np.pi, 49)
    return centre + obstacle.radius * np.column_stack([np.cos(angle), np.sin(angle)])


def _draw_obstacles(ax, run: RunData) -> None:  # type: ignore[no-untyped-def]
    """Each obstacle where it appears (and where it is at the closest approach, if it
    moves), and the robot's collision spheres at the closest approach."""
    obstacles, t = run_obstacles(run), run.data["t"]
    for i, obstacle in enumerate(obstacles):
        start = np.asarray(obstacle.position[:2])
        outline = _obstacle_outline(obstacle, start)
        label = f"{obstacle.name} (from {obstacle.appears_at:.1f} s)"
        ax.fill(*outline.T, color="tab:red", alpha=0.35, label=label if i < 6 else None)
        if any(obstacle.velocity[:2]):
            end = start + (t[-1] - obstacle.appears_at) * np.asarray(obstacle.velocity[:2])
            ax.plot(*np.array([start, end]).T, ":", color="tab:red", lw=1)
    clearance = run.data.get("min_clearance")
    if not obstacles or clearance is None or not np.isfinite(clearance).any():
        return
    from mmtrack.model.collision import robot_spheres, sphere_centres
    from mmtrack.model.robot_file import robot_from_record

    robot = robot_from_record(run.meta, str(run.meta.get("source", "")))
    if robot is None:  # files before 0.3 record no robot
        return
    k = int(np.nanargmin(np.where(np.isfinite(clearance), clearance, np.nan)))
    L = StateLayout(robot.n_arm)
    spheres = robot_spheres(robot)
    centres, _ = sphere_centres(
        robot, spheres, run.data["state"][k, L.pose], run.data["state"][k, L.q]
    )
    angle = np.linspace(0, 2 * np.pi, 25)
    for j, (centre, radius) in enumerate(zip(centres, spheres.radii)):
        ax.plot(centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle),
                color="black", lw=0.6, alpha=0.6,
                label=f"collision spheres at the closest approach ({t[k]:.1f} s, "
                f"{1e3 * clearance[k]:.0f} mm)" if j == 0 else None)  # fmt: skip
    for obstacle in obstacles:
        if any(obstacle.velocity[:2]) and t[k] >= obstacle.appears_at:
            at = np.asarray(obstacle.position[:2]) + (t[k] - obstacle.appears_at) * np.asarray(
                obstacle.velocity[:2]
            )
            ax.plot(*_obstacle_outline(obstacle, at).T, color="tab:red", lw=1)


def _clearance(plt, run: RunData):  # type: ignore[no-untyped-def]
    """Minimum clearance to the obstacles over time, with the controller's margin and the
    collisions (a note when the run has no obstacle)."""
    t, clearance = run.data["t"], run.data.get("min_clearance")
    fig, ax = plt.subplots(figsize=(10, 4.5))
    _phases(ax, run)
    if clearance is not None and np.isfinite(clearance).any():
        ax.plot(
            t,
            1e3 * np.where(np.isfinite(clearance), clearance, np.nan),
            color="tab:blue",
            label="minimum clearance",
        )
        margin = (run.meta.get("config") or {}).get("mpc", {}).get("obstacle_margin")
        if margin is not None and run.meta.get("controller") != "classical":
            ax.axhline(
                1e3 * margin,
                color="tab:orange",
                ls="--",
                label=f"controller margin {1e3 * margin:.0f} mm",
            )
        ax.axhline(0.0, color="tab:red", lw=1, label="contact")
        hits = [c["t"] for c in run.collisions]
        if hits:
            ax.plot(
                hits, np.zeros(len(hits)), "x", color="tab:red", label=f"collisions ({len(hits)})"
            )
        ax.legend(loc="upper right", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no obstacle in this run", transform=ax.transAxes, ha="center")
    ax.set(
        title="Clearance of the robot's collision spheres to the obstacles\n",
        xlabel="time [s]",
        ylabel="clearance [mm]",
    )
    return fig


def _ee_error(plt, run: RunData):  # type: ignore[no-untyped-def]
    t, e = run.data["t"], run.data["errors"]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    _phases(ax, run)
    ax.plot(t, 1e3 * e[:, 0], color="tab:blue", label="EE position error")
    goal = run.goal_event
    reached = goal is not None and goal["event"] == REACHED
    outcome = "" if goal is None else f" (goal {'reached' if reached else 'not reached'})"
    title = f"End-effector tracking error{outcome}\n"
    ax.set(title=title, xlabel="time [s]", ylabel="position error [mm]")
    twin = ax.twinx()
    twin.plot(t, np.degrees(e[:, 1]), color="tab:orange", alpha=0.7, label="EE orientation error")
    twin.set_ylabel("orientation error [deg]")
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="upper right")
    return fig


SIGNED_PANELS = (
    ("ee_error_tool", "EE error in the tool frame [mm]", ("x", "y", "z")),
    ("ee_error_world", "EE error in the world [mm]", ("x", "y", "z")),
    ("base_error_track", "base error [mm]", ("along track", "cross track (left +)")),
)


def _signed(plt, run: RunData):  # type: ignore[no-untyped-def]
    """The signed errors, measured minus reference: which way the robot is off."""
    t, d = run.data["t"], run.data
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for ax, (name, label, columns) in zip(axes, SIGNED_PANELS, strict=True):
        _phases(ax, run, labels=ax is axes[0])
        if name not in d:
            ax.text(0.5, 0.5, "not recorded (a file written before 0.3)", transform=ax.transAxes)
            continue
        for j, column in enumerate(columns):
            ax.plot(t, 1e3 * d[name][:, j], label=column)
        ax.set_ylabel(label)
        if name == "base_error_track":
            twin = ax.twinx()
            twin.plot(t, np.degrees(d[name][:, 2]), color="tab:gray", alpha=0.7)
            twin.set_ylabel("heading error [deg]", color="tab:gray")
        ax.legend(loc="upper left", fontsize=8)
    axes[0].set_title("Signed tracking errors (measured − reference)\n")
    axes[-1].set_xlabel("time [s]")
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
    for k, (ax, (label, values, limit)) in enumerate(zip(axes.ravel(), series, strict=False)):
        _phases(ax, run, labels=k < cols)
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
        _phases(ax, run, labels=k < 2)
        ax.plot(t, run.reference.q[:, k], "--", color="gray", label="reference")
        ax.plot(t, q[:, k], color="tab:blue", lw=1, label="simulated")
        ax.set_ylabel(f"{run.joints[k]} [rad]", fontsize=8)
    axes.ravel()[0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Arm joints vs reference")
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.07, hspace=0.3, wspace=0.22)
    return fig


def write_report(
    run: RunData, folder: Path, overwrite: bool = False, fmt: str = "png", dpi: int = 100
) -> list[Path]:
    """Write the plots of ``run`` into ``folder`` (created if missing, its parent not) as
    ``fmt`` (:data:`FIGURE_FORMATS`; ``dpi`` for PNG and the raster parts of the others)."""
    if fmt not in FIGURE_FORMATS:
        raise UsageError(f"--format must be one of {', '.join(FIGURE_FORMATS)}, got {fmt!r}")
    if not 10 <= dpi <= 1200:
        raise UsageError(f"--dpi must be in 10..1200, got {dpi}")
    plt = _pyplot()
    if not folder.parent.is_dir():
        raise IOFailure(f"{folder.parent}: no such folder")
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise IOFailure(f"{folder}: cannot create folder ({exc.strerror})") from exc
    targets = [folder / f"{name}.{fmt}" for name in PLOTS]
    for target in targets:
        check_target(target, overwrite)
    makers = (_top_view, _ee_error, _actuators, _controller_time, _joints, _clearance, _signed)
    for target, make in zip(targets, makers, strict=True):
        fig = make(plt, run)
        with atomic_path(target, overwrite) as tmp:
            fig.savefig(tmp, dpi=dpi, format=fmt)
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
