"""The LTV-MPC's input-rate (jerk) rows: merged rows bound exactly what the per-stage rows
bound, and the closed loop keeps the commanded base jerk within its limits."""

from types import SimpleNamespace

import numpy as np
import pytest

from mmtrack.control.basis import scalar_basis
from mmtrack.control.input_rate import InputRateRows, jerk_limits
from mmtrack.jobs.simulate import load_simulate_config, make_controller
from mmtrack.model.limits import jerk_usage
from mmtrack.model.state import StateLayout
from mmtrack.sim.loop import InitialOffset, simulate
from mmtrack.sim.plant import Plant, PlantConfig
from mmtrack.sim.scenario import Scenario


def fake_reference(rng, K=120, n=6, dt=0.02):
    """Only what the rows read: the period and the accelerations, jerk within limits."""
    return SimpleNamespace(
        dt=dt,
        v_dot=np.cumsum(rng.uniform(-0.1, 0.1, K)),
        omega_dot=np.cumsum(rng.uniform(-0.3, 0.3, K)),
        qdd=np.cumsum(rng.uniform(-0.4, 0.4, (K, n)), axis=0),
    )


def per_stage_slack(robot, ref, scalar, k, previous, theta, margin):
    """Smallest distance to a bound over every stage and channel (fractions of the limit),
    computed stage by stage."""
    N, p = scalar.shape
    nu = 2 + robot.n_arm
    a = np.column_stack((ref.v_dot, ref.omega_dot, ref.qdd))
    a = np.vstack((a, np.zeros((N + 1, nu))))
    du = scalar @ theta.reshape(p, nu)  # δũ_i (N, nu)
    step = (1 - margin) * jerk_limits(robot) * ref.dt
    worst = np.inf
    for i in range(N):
        change = du[i] - (du[i - 1] if i else previous)
        a_change = a[k + i] - a[max(k + i - 1, 0)]
        total = (change + a_change) / step  # the commanded acceleration's change
        worst = min(worst, float(np.min(1.0 - np.abs(total))))
    return worst


@pytest.mark.parametrize(
    ("kind", "N", "p"),
    [("linear", 40, 4), ("linear", 30, 7), ("identity", 12, 12), ("bspline", 20, 6)],
)
def test_merged_rows_bound_what_the_stages_bound(robot, kind, N, p):
    rng = np.random.default_rng(N + p)
    ref = fake_reference(rng)
    scalar = scalar_basis(kind, N, p)
    rows = InputRateRows(robot, ref, scalar, margin=0.002)
    nu = 2 + robot.n_arm
    for k in (0, 1, 37, 110):  # the start, inside, and past the end (held at rest)
        previous = rng.normal(0.0, 0.01, nu)
        coeff, lower, upper = rows.rows(k, previous)  # S = I: δũ = δu
        assert coeff.shape[0] < (N + 1) * nu or kind == "identity"
        for _ in range(20):
            theta = rng.normal(0.0, 0.02, p * nu)
            value = coeff @ theta
            merged = float(np.min(np.minimum(upper - value, value - lower)))
            # rows are in fractions of the limit: the slack to the nearest bound matches up
            # to the symmetric form of the per-stage check (|change| ≤ 1)
            stage = per_stage_slack(robot, ref, scalar, k, previous, theta, 0.002)
            assert (merged >= 0) == (stage >= 0)
            assert merged == pytest.approx(stage, abs=1e-9)


def test_arm_rows_only_when_asked(robot):
    rng = np.random.default_rng(0)
    scalar = scalar_basis("linear", 40, 4)
    base = InputRateRows(robot, fake_reference(rng), scalar, 0.002, arm=False)
    both = InputRateRows(robot, fake_reference(rng), scalar, 0.002, arm=True)
    assert list(base.channels) == [0, 1]
    assert list(both.channels) == list(range(2 + robot.n_arm))


def test_the_closed_loop_keeps_the_base_jerk_within_its_limit(robot, shipped_reference):
    """A 5 cm / 5° recovery asks for sudden base accelerations: the rows keep the commanded
    v̇, ω̇ within one period's jerk of each other; without them the base command jumps
    (measured 1.17× on this plan; 1.39× before the consistent reference)."""
    reference = shipped_reference("straight_pass.yaml")
    offset = InitialOffset(0.05, 0.05, np.radians(5.0))
    peaks = {}
    for rows in ("base", "none"):
        config = load_simulate_config(None, None, [f"mpc.jerk_rows={rows}"])
        controller = make_controller(robot, config, Scenario())
        run = simulate(robot, Plant(robot, PlantConfig()), reference, controller, offset)
        L = StateLayout(robot.n_arm)
        usage = jerk_usage(
            robot.limits,
            robot.joint_names,
            reference.dt,
            run.command[:, L.base_input],
            run.command[:, L.tau],
        )
        peaks[rows] = max(usage["base_v_ddot"].max(), usage["base_omega_ddot"].max())
    assert peaks["base"] <= 1.0 + 2e-3  # soft rows: within 0.2 % of the limit
    assert peaks["none"] > 1.1
