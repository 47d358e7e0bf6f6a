"""``mmtrack sweep``: cases, the Wilson interval, the process pool and a real Dask
``LocalCluster`` giving the same rows, resume, failing cases, Ctrl-C, the report."""

import math
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.errors import ConfigError
from mmtrack.io.text import to_json
from mmtrack.jobs import sweep as sweep_job
from mmtrack.jobs.sweep import grid_config, run_sweep, sweep_report
from mmtrack.sweep.cases import expand
from mmtrack.sweep.report import group_report, wilson
from mmtrack.sweep.results import read_results
from mmtrack.sweep.worker import run_case
from tests.strict import strict_json

from .conftest import TRAJECTORIES

runner = CliRunner()
PLAN = str(TRAJECTORIES / "straight_pass.yaml")
TIMING = ("wall_s", "step_median_ms", "step_p95_ms")


def test_wilson_interval_known_values():
    low, high = wilson(5, 10)
    assert low == pytest.approx(0.2366, abs=1e-4) and high == pytest.approx(0.7634, abs=1e-4)
    low, high = wilson(120, 120)  # the published >99 % of 120 trials: at best 97 % assured
    assert high == 1.0 and low == pytest.approx(0.9690, abs=1e-4)
    assert wilson(0, 0) == (0.0, 1.0)


@given(st.integers(1, 10_000).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_interval_contains_the_rate(case):
    successes, n = case
    low, high = wilson(successes, n)
    assert 0.0 <= low <= successes / n <= high <= 1.0
    assert (low == 0.0) == (successes == 0) and (high == 1.0) == (successes == n)


def test_grid_and_case_ids(tmp_path):
    plan = tmp_path / "p.yaml"
    plan.write_bytes((TRAJECTORIES / "straight_pass.yaml").read_bytes())
    cfg = grid_config(
        [str(plan)],
        ["nominal", "payload"],
        ["ltv_mpc", "classical"],
        "3:6",
        ["mpc.horizon=20,40"],
        None,
    )
    cases = expand(cfg, tmp_path)
    assert len(cases) == 2 * 2 * 2 * 3
    ids = {c.case_id for c in cases}
    assert len(ids) == len(cases)  # every case its own id
    assert ids == {c.case_id for c in expand(cfg, tmp_path)}  # the same on every expansion
    plan.write_text(plan.read_text() + "\n# another plan\n")
    assert not ids & {c.case_id for c in expand(cfg, tmp_path)}  # the plan's content counts
    with pytest.raises(ConfigError, match="--seeds"):
        grid_config([str(plan)], [], [], "10", [], None)
    with pytest.raises(ConfigError, match="seeds"):
        grid_config([str(plan)], [], [], "5:5", [], None)


def _rows(path):
    return pd.read_parquet(path).drop(columns=list(TIMING))


def test_pool_and_dask_local_cluster_give_the_same_rows(tmp_path):
    cfg = grid_config([PLAN], ["nominal", "part_offset"], ["ltv_mpc"], "0:2", [], None)
    pool = run_sweep(cfg, tmp_path, tmp_path / "pool.parquet", jobs=2)
    dask = run_sweep(cfg, tmp_path, tmp_path / "dask.parquet", jobs=2, scheduler="local")
    assert pool.ran == dask.ran == 4 and dask.workers == 2
    pd.testing.assert_frame_equal(
        _rows(tmp_path / "pool.parquet"), _rows(tmp_path / "dask.parquet")
    )
    frame = pd.read_parquet(tmp_path / "pool.parquet")  # readable by pandas in one line
    assert list(frame["status"]) == ["ok"] * 4 and frame["success"].all()
    nominal = frame[frame["scenario"] == "nominal"]
    assert (nominal["ee_rms_mm"] < 0.1).all() and frame["grasp_error_mm"].notna().all()
    # the part offset is drawn from the seed: the seeds differ there, not nominally
    offset = frame[frame["scenario"] == "part_offset"]["grasp_error_mm"]
    assert offset.iloc[0] != offset.iloc[1]


def test_resume_skips_done_cases_and_failures_are_rows(tmp_path):
    out = tmp_path / "r.parquet"
    settings = ["plant.dt=0.001,0.5"]  # 0.5 s: longer than the control period, refused
    cfg = grid_config([PLAN], [], [], "0:1", settings, None)
    first = run_sweep(cfg, tmp_path, out, jobs=2)
    assert first.ran == 2
    statuses = {r["setting"]: (r["status"], r["message"]) for r in read_results(out)}
    assert statuses["plant.dt=0.001"][0] == "ok"
    status, message = statuses["plant.dt=0.5"]
    assert status == "error" and "longer than the control period" in message
    again = run_sweep(cfg, tmp_path, out, jobs=1)
    assert again.ran == 0 and again.skipped == 2 and len(again.rows) == 2
    more = run_sweep(grid_config([PLAN], [], [], "0:2", settings, None), tmp_path, out, jobs=1)
    assert more.ran == 2 and more.skipped == 2 and len(read_results(out)) == 4


def test_a_changed_plan_is_an_error_row(tmp_path):
    plan = tmp_path / "p.yaml"
    plan.write_bytes((TRAJECTORIES / "straight_pass.yaml").read_bytes())
    (case,) = expand(grid_config([str(plan)], [], [], "0:1", [], None), tmp_path)
    assert Path(case.plan).is_absolute()
    plan.write_text(plan.read_text() + "\n# edited meanwhile\n")
    row = run_case(case)
    assert row["status"] == "error" and "content changed" in row["message"]


def test_interrupt_keeps_every_finished_row(tmp_path, monkeypatch):
    class Interrupted:
        workers = 1

        def run(self, function, cases):
            yield {**function(cases[0])}
            raise KeyboardInterrupt

        def close(self, cancel=False):
            self.cancelled = cancel

    monkeypatch.setattr(sweep_job, "executor", lambda jobs, scheduler: Interrupted())
    out = tmp_path / "r.parquet"
    cfg = grid_config([PLAN], [], [], "0:3", [], None)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(cfg, tmp_path, out)
    rows = read_results(out)
    assert len(rows) == 1 and rows[0]["status"] == "ok"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".mmtrack-")]


def test_report_groups_rates_and_tails(tmp_path):
    out = tmp_path / "r.parquet"
    run_sweep(grid_config([PLAN], ["nominal"], [], "0:2", [], None), tmp_path, out, jobs=2)
    (group,) = sweep_report(out)
    assert group["cases"] == 2 and group["success_rate"] == 1.0
    assert group["interval_95"] == pytest.approx(wilson(2, 2))
    assert group["grasp_error_mm"]["max"] < 0.1 and group["failures"] == {}
    assert math.isfinite(group["ee_rms_mm"]["p99"])


def test_sweep_cli(tmp_path):
    out = tmp_path / "r.parquet"
    args = ["sweep", PLAN, "--seeds", "0:1", "-o", str(out), "--json", "-q", "--jobs", "1"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert strict_json(result.stdout)["ran"] == 1
    report = runner.invoke(app, ["sweep-report", str(out), "--json"])
    assert report.exit_code == 0, report.output
    assert strict_json(report.stdout)["groups"][0]["successes"] == 1
    assert "Wilson" in report.stderr
    png = tmp_path / "sweep.png"
    drawn = runner.invoke(app, ["sweep-report", str(out), "--plot", str(png)])
    assert drawn.exit_code == 0, drawn.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = runner.invoke(app, ["sweep-report", str(out), "--plot", str(png)])
    assert again.exit_code == 5 and "--force" in again.stderr  # never overwritten silently
    # a file that is not a results file is never overwritten: exit 3, untouched
    other = tmp_path / "notes.parquet"
    other.write_text("my notes")
    result = runner.invoke(app, ["sweep", PLAN, "--seeds", "0:1", "-o", str(other), "-q"])
    assert result.exit_code == 3 and "not a readable sweep results file" in result.stderr
    assert other.read_text() == "my notes" and "Traceback" not in result.output
    result = runner.invoke(app, ["sweep", PLAN, "--seeds", "x", "-o", str(out)])
    assert result.exit_code == 3 and "--seeds must be START:STOP" in result.stderr
    result = runner.invoke(app, ["sweep-report", str(tmp_path / "missing.parquet")])
    assert result.exit_code == 3 and "no such results file" in result.stderr


def test_sweep_definition_file(tmp_path):
    definition = tmp_path / "sweep.yaml"
    definition.write_text(
        f"plans: [{PLAN}]\nscenarios: [nominal]\ncontrollers: [ltv_mpc]\nseeds: [0, 1]\n"
    )
    out = tmp_path / "r.parquet"
    result = runner.invoke(app, ["sweep", str(definition), "-o", str(out), "-q", "--jobs", "1"])
    assert result.exit_code == 0, result.output
    assert len(read_results(out)) == 1
    # plain progress: the cases, not every case's stages (the workers write to the real
    # stderr: a child process, not the runner)
    out2 = tmp_path / "r2.parquet"
    args = ["sweep", str(definition), "-o", str(out2), "--progress", "plain", "--jobs", "1"]
    plain = subprocess.run(
        [sys.executable, "-m", "mmtrack", *args], capture_output=True, text=True, timeout=300
    )
    assert plain.returncode == 0 and "cases 1/1" in plain.stderr, plain.stderr
    assert "building the controller" not in plain.stderr
    definition.write_text(f"plans: [{PLAN}]\nseed: [0, 1]\n")  # unknown key
    result = runner.invoke(app, ["sweep", str(definition), "-o", str(out), "-q"])
    assert result.exit_code == 3 and "seed" in result.stderr


@pytest.mark.parametrize("name", ["shipped_plans", "realistic", "controllers"])
def test_shipped_sweep_definitions_expand(name):
    from mmtrack.jobs.sweep import sweep_definition

    path = TRAJECTORIES.parent / "configs" / "sweeps" / f"{name}.yaml"
    definition = sweep_definition(path)
    assert definition is not None
    cases = expand(definition, path.parent)
    assert cases and all(Path(c.plan).is_file() for c in cases)
    assert len({c.case_id for c in cases}) == len(cases)


def test_grids_are_a_union_of_grids(tmp_path):
    """``grids:`` replace the keys they give; a case in two grids runs once; a grid's bad
    seeds are refused like the definition's."""
    from mmtrack.config import from_dict
    from mmtrack.sweep.cases import SweepConfig

    base = {"plans": [PLAN], "seeds": [0, 2]}
    grids = [
        {"controllers": ["ltv_mpc", "classical"], "scenarios": ["nominal", "part_offset"]},
        {"controllers": ["nmpc_gn"], "scenarios": ["nominal"], "seeds": [0, 1]},
        {"controllers": ["ltv_mpc"], "scenarios": ["nominal"]},  # already in the first
    ]
    cases = expand(from_dict(SweepConfig, {**base, "grids": grids}), tmp_path)
    assert len(cases) == 2 * 2 * 2 + 1
    assert {(c.controller, c.scenario, c.seed) for c in cases if c.controller == "nmpc_gn"} == {
        ("nmpc_gn", "nominal", 0)
    }
    with pytest.raises(ConfigError, match="seeds"):
        from_dict(SweepConfig, {**base, "grids": [{"seeds": [3, 1]}]})


def test_a_case_is_the_run_simulate_gives(tmp_path):
    """A sweep row and `mmtrack simulate --seed` agree for a scenario drawn per seed."""
    import hashlib

    from mmtrack.jobs.simulate import load_simulate_config, run_simulate
    from mmtrack.sweep.cases import Case
    from mmtrack.sweep.worker import run_case

    plan = str(TRAJECTORIES / "straight_pass.yaml")
    digest = hashlib.sha256(Path(plan).read_bytes()).hexdigest()
    row = run_case(Case(plan, digest, "realistic", "ltv_mpc", (), 4, "smb_ur5"))
    stats = run_simulate(
        plan, load_simulate_config(None, None, []), scenarios=["realistic"], seed=4
    ).statistics
    assert row["status"] == "ok"
    assert row["ee_rms_mm"] == stats.errors.ee_pos_rms_mm
    assert row["grasp_error_mm"] == stats.scenario.grasp_error_max_mm


def test_report_of_a_group_that_all_errored_is_strict_json(tmp_path):
    out = tmp_path / "r.parquet"
    run_sweep(grid_config([PLAN], ["nominal"], [], "0:1", [], None), tmp_path, out)
    rows = [{**r, "status": "error", "success": False} for r in read_results(out)]
    (group,) = group_report(rows)
    assert math.isnan(group["collision_rate"])  # no case ran: the rate is undefined
    doc = strict_json(to_json({"groups": [group]}))
    assert doc["groups"][0]["collision_rate"] is None
    assert doc["groups"][0]["violation_rate"] is None
    with pytest.raises(ValueError, match="not JSON"):
        strict_json('{"x": NaN}')
