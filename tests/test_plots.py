"""What the plots show of a run with obstacles: each obstacle on the top view from when it
appears, the collision spheres at the closest approach, the clearance over time with the
controller's margin, and the phases along every time axis."""

import matplotlib
import numpy as np
import pytest
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.jobs.export import load_run
from mmtrack.model.trajectory import PHASES
from mmtrack.report import plots

from .conftest import TRAJECTORIES

matplotlib.use("Agg")
import matplotlib.pyplot as plt

runner = CliRunner()


@pytest.fixture(scope="module")
def obstacle_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("plots") / "run.h5"
    plan = str(TRAJECTORIES / "straight_pass.yaml")
    result = runner.invoke(
        app, ["simulate", plan, "--scenario", "obstacle_path", "-o", str(out), "-q"]
    )
    assert result.exit_code == 0, result.output
    return load_run(str(out))


def labels(ax):
    return ax.get_legend_handles_labels()[1]


def test_top_view_draws_obstacles_and_the_closest_approach(obstacle_run):
    fig = plots._top_view(plt, obstacle_run)
    [ax] = fig.axes
    names = [o["name"] for o in obstacle_run.meta["scenario"]["obstacles"]]
    assert all(any(label.startswith(name) for label in labels(ax)) for name in names)
    clearance = obstacle_run.data["min_clearance"]
    k = int(np.nanargmin(np.where(np.isfinite(clearance), clearance, np.nan)))
    closest = [label for label in labels(ax) if "closest approach" in label]
    assert closest == [
        f"collision spheres at the closest approach ({obstacle_run.data['t'][k]:.1f} s, {1e3 * clearance[k]:.0f} mm)"
    ]
    plt.close(fig)


def test_clearance_plot_has_the_margin_and_the_series(obstacle_run):
    fig = plots._clearance(plt, obstacle_run)
    [ax] = fig.axes
    margin = obstacle_run.meta["config"]["mpc"]["obstacle_margin"]
    assert f"controller margin {1e3 * margin:.0f} mm" in labels(ax)
    [series] = [line for line in ax.get_lines() if line.get_label() == "minimum clearance"]
    shown = series.get_ydata()
    expected = 1e3 * obstacle_run.data["min_clearance"]
    finite = np.isfinite(expected)
    assert np.allclose(np.asarray(shown)[finite], expected[finite])
    plt.close(fig)


@pytest.mark.parametrize("maker", ["_ee_error", "_actuators", "_joints", "_clearance"])
def test_every_time_plot_names_the_phases(obstacle_run, maker):
    fig = getattr(plots, maker)(plt, obstacle_run)
    texts = {t.get_text() for ax in fig.axes for t in ax.texts}
    present = {PHASES[int(p)] for p in np.unique(obstacle_run.reference.phase)}
    assert present <= texts
    plt.close(fig)
