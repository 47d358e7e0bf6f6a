"""The ``mmtrack export`` and ``mmtrack compare`` jobs as library calls."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from mmtrack.choices import EXPORT_FORMATS, EXPORT_WHAT
from mmtrack.errors import InputError, IOFailure, UsageError
from mmtrack.io.hdf5 import read_run
from mmtrack.io.text import to_json
from mmtrack.model.robot import RobotModel
from mmtrack.report.compare import compare_rows
from mmtrack.report.run import RunData
from mmtrack.report.statistics import run_statistics
from mmtrack.report.tables import Table, command_table, error_table, resample, ros_trajectory
from mmtrack.report.writers import table_csv, table_dict

WHAT, FORMATS = EXPORT_WHAT, EXPORT_FORMATS


def load_run(source: str, data: bytes | None = None) -> RunData:
    """Read a run file from a path, or from ``data`` (stdin bytes)."""
    if data is not None:
        reference, datasets, meta = read_run(data, source)
    else:
        reference, datasets, meta = read_run(Path(source))
    return RunData(reference, datasets, meta)


def tables(run: RunData, what: str, rate: float | None) -> dict[str, Table]:
    """The tables ``what`` asks for, resampled to ``rate`` [Hz] if given."""
    out: dict[str, Table] = {}
    if what in ("commands", "all"):
        out["commands"] = command_table(run)
    if what in ("errors", "all"):
        out["errors"] = error_table(run)
    if rate is not None:
        out = {name: resample(table, rate) for name, table in out.items()}
    return out


def render_text(run: RunData, what: str, fmt: str, rate: float | None, suffix: str = "") -> str:
    """CSV, JSON or ROS-shaped (JSON or YAML by ``suffix``) text of the export."""
    if what not in WHAT:
        raise UsageError(f"--what must be one of {', '.join(WHAT)}, got {what!r}")
    chosen = tables(run, what, rate)
    if fmt == "csv":
        if len(chosen) != 1:
            raise UsageError(
                "CSV holds one table: use --what commands or --what errors "
                "(or --format json/hdf5 for all)"
            )
        return table_csv(next(iter(chosen.values())))
    if fmt == "json":
        if what == "summary":
            return to_json(run_statistics(run).to_dict())
        doc: dict[str, Any] = {name: table_dict(t) for name, t in chosen.items()}
        if what == "all":
            doc["summary"] = run_statistics(run).to_dict()
        return to_json(doc)
    if fmt == "ros":
        if what != "commands":
            raise UsageError("--format ros exports commands: use --what commands")
        doc = ros_trajectory(chosen["commands"], run.joints)
        if suffix in (".yaml", ".yml"):
            dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml: ~20x faster
            return yaml.dump(doc, Dumper=dumper, sort_keys=False)
        return to_json(doc)
    raise UsageError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")


def _run_robot(run: RunData, source: str) -> RobotModel:
    from mmtrack.model.robot_file import robot_from_record

    robot = robot_from_record(run.meta, source)
    if robot is None:
        raise InputError(f"{source}: the run file records no robot (written before 0.3)")
    return robot


def write_rosbag(run: RunData, source: str, folder: Path, overwrite: bool) -> int:
    """The run as a rosbag2 folder (MCAP, :mod:`mmtrack.report.rosbag`); messages written."""
    from mmtrack.report.rosbag import write_run_bag

    return write_run_bag(_run_robot(run, source), run, folder, overwrite)


def write_rerun(run: RunData, source: str, path: Path, overwrite: bool) -> int:
    """The run as a Rerun recording (:mod:`mmtrack.report.rerun`); entities written."""
    from mmtrack.report.rerun import write_recording

    return write_recording(_run_robot(run, source), run, path, overwrite)


def hdf5_payload(
    run: RunData, what: str, rate: float | None
) -> tuple[dict[str, tuple[dict[str, Any], dict[str, str]]], dict[str, Any]]:
    """Tables and report for :func:`mmtrack.io.hdf5.write_export`."""
    if what not in WHAT:
        raise UsageError(f"--what must be one of {', '.join(WHAT)}, got {what!r}")
    chosen = tables(run, what, rate)
    groups = {name: (t.columns, t.units) for name, t in chosen.items()}
    return groups, run_statistics(run).to_dict()


def compare(sources: list[str]) -> list[dict[str, Any]]:
    """Headline figures of several run files, one row each."""
    if not sources:
        raise UsageError("compare needs at least one run file")
    reports = []
    for source in sources:
        try:
            reports.append(
                (source, run_statistics(load_run(source)))
            )  # as given: two run.h5 differ
        except IOFailure:
            raise
        except (KeyError, ValueError) as exc:
            raise InputError(f"{source}: cannot summarize this run ({exc})") from exc
    return compare_rows(reports)
