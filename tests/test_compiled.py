"""The generated dynamics: compiled C, its CasADi twin, and pinocchio's independent path.

Pinocchio's CRBA, RNEA and analytic derivatives are the independent reference: the
generated functions must give the same states, rates and Jacobians to rounding, on the
UR5 and on a 7-joint arm. The fallback without a compiler (CasADi's virtual machine on
the same functions) must give the compiled path's closed-loop runs to 1e-9 on states and
commands for every shipped controller config, and be chosen with a one-line notice.
"""

from importlib import resources

import numpy as np
import pytest

from mmtrack.control import linearize
from mmtrack.errors import ConfigError
from mmtrack.jobs.simulate import load_simulate_config, make_controller
from mmtrack.model import compiled
from mmtrack.model.compiled.library import CompiledDynamics
from mmtrack.model.compiled.virtual import VirtualDynamics
from mmtrack.model.robot import load_robot
from mmtrack.sim.loop import InitialOffset, simulate
from mmtrack.sim.plant import Plant

from .conftest import ROOT
from .test_custom_robot import make_7dof
from .test_simulate import truncated

CONTROLLERS = sorted(
    p.stem
    for p in resources.files("mmtrack.configs").joinpath("controllers").iterdir()
    if p.name.endswith(".yaml")
)


def python_plant(robot, monkeypatch, backend="pinocchio", **kwargs):
    with monkeypatch.context() as m:
        m.setenv("MMTRACK_BACKEND", backend)
        return Plant(robot, **kwargs)


def random_point(rng, n=6):
    x = np.concatenate(
        (rng.uniform(-2, 2, 3), rng.uniform(-1, 1, 2), rng.uniform(-2, 2, n), rng.uniform(-1, 1, n))
    )
    return x, np.concatenate((rng.uniform(-1, 1, 2), rng.uniform(-20, 20, n)))


@pytest.fixture(scope="module")
def plants(robot):
    """(compiled, python) plant pairs with slip, model mismatch and a payload."""
    kwargs = {"slip_longitudinal": 0.08, "slip_lateral_gain": 0.03, "mass_scale": 1.2}
    mp = pytest.MonkeyPatch()
    fast, slow = Plant(robot, **kwargs), python_plant(robot, mp, **kwargs)
    for plant in (fast, slow):
        plant.set_payload(2.5)
    assert isinstance(fast.generated, CompiledDynamics) and slow.generated is None
    return fast, slow


def test_plant_period_matches_python(plants):
    fast, slow = plants
    rng = np.random.default_rng(0)
    for _ in range(10):
        x, u = random_point(rng)
        for a, b in zip(fast.advance_sampled(x, u, 0.02), slow.advance_sampled(x, u, 0.02)):
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(
            fast.rk4(x, u, 0.02), slow.rk4(x, u, 0.02), rtol=1e-11, atol=1e-11
        )
        xdot = fast.generated.derivative(x, u, fast.parameters)
        np.testing.assert_allclose(xdot, slow.derivative(x, u), rtol=1e-11, atol=1e-11)


def test_parameters_follow_the_payload(robot):
    plant = Plant(robot)
    before = plant.parameters.copy()
    plant.set_payload(3.0)
    assert not np.array_equal(plant.parameters, before)  # recomputed, not stale
    plant.set_payload(0.0)
    np.testing.assert_array_equal(plant.parameters, before)


def test_step_jacobians_match_python_and_finite_differences(robot, monkeypatch):
    fast, slow = Plant(robot), python_plant(robot, monkeypatch)
    rng = np.random.default_rng(1)
    x, u = random_point(rng)
    h = 0.02
    x1, A, B = linearize.rk4_step_jacobians(fast, x, u, h)
    x2, A2, B2 = linearize.rk4_step_jacobians(slow, x, u, h)
    np.testing.assert_allclose(x1, x2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(A, A2, rtol=1e-8, atol=1e-8 * np.abs(A2).max())
    np.testing.assert_allclose(B, B2, rtol=1e-8, atol=1e-8 * np.abs(B2).max())
    eps = 1e-6  # central differences of the compiled step itself
    for j in range(x.size):
        e = np.zeros(x.size)
        e[j] = eps
        column = (fast.rk4(x + e, u, h) - fast.rk4(x - e, u, h)) / (2 * eps)
        np.testing.assert_allclose(A[:, j], column, rtol=1e-5, atol=1e-6)
    for j in range(u.size):
        e = np.zeros(u.size)
        e[j] = eps
        column = (fast.rk4(x, u + e, h) - fast.rk4(x, u - e, h)) / (2 * eps)
        np.testing.assert_allclose(B[:, j], column, rtol=1e-5, atol=1e-6)


def test_linearization_along_a_rollout_matches_python(robot, monkeypatch, straight_reference):
    from mmtrack.model.state import reference_trajectory

    fast, slow = Plant(robot), python_plant(robot, monkeypatch)
    X, U = reference_trajectory(straight_reference)
    k, N = 150, 40
    rng = np.random.default_rng(2)
    dx0, dU = 1e-3 * rng.normal(size=X.shape[1]), 0.05 * rng.normal(size=(N, U.shape[1]))
    args = (X[k : k + N + 1], U[k : k + N], dx0, dU, straight_reference.dt)
    for a, b in zip(linearize.linearize_along(fast, *args), linearize.linearize_along(slow, *args)):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max())


def test_virtual_machine_equals_the_compiled_library(plants, monkeypatch, robot):
    """The fallback evaluates the same functions: the same numbers, bit for bit."""
    fast = plants[0]
    twin = python_plant(
        robot,
        monkeypatch,
        "casadi",
        **{"slip_longitudinal": 0.08, "slip_lateral_gain": 0.03, "mass_scale": 1.2},
    )
    twin.set_payload(2.5)
    assert isinstance(twin.generated, VirtualDynamics)
    rng = np.random.default_rng(4)
    for _ in range(5):
        x, u = random_point(rng)
        for a, b in zip(fast.advance_sampled(x, u, 0.02), twin.advance_sampled(x, u, 0.02)):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(
            linearize.rk4_step_jacobians(fast, x, u, 0.02),
            linearize.rk4_step_jacobians(twin, x, u, 0.02),
        ):
            np.testing.assert_array_equal(a, b)
    X = np.array([fast.rk4(x, u, 0.02 * i) for i in range(41)])
    dx0, dU = 1e-3 * rng.normal(size=17), 0.05 * rng.normal(size=(40, 8))
    U = np.repeat(u[None], 40, axis=0)
    args = (X, U, dx0, dU, 0.02)
    for a, b in zip(linearize.linearize_along(fast, *args), linearize.linearize_along(twin, *args)):
        np.testing.assert_array_equal(a, b)


def _run(robot, ref, cfg, backend, monkeypatch, controller=None):
    monkeypatch.setenv("MMTRACK_BACKEND", backend)
    plant = Plant(robot)
    offset = InitialOffset(x=0.03, y=-0.02, theta=0.035)
    return simulate(robot, plant, ref, controller or make_controller(robot, cfg), offset)


def _assert_same_run(robot, fast, slow):
    """States to 1e-9 of their scale (1 m, 1 rad; the twist and the joint speeds of their
    limits), commands to 1e-9 of the actuator limits."""
    lim, n = robot.limits, robot.n_arm
    scale = np.concatenate(([1.0, 1.0, 1.0, lim.base_v, lim.base_omega], np.ones(n), robot.qd_max))
    assert (np.abs(fast.state - slow.state) / scale).max() <= 1e-9
    assert (np.abs(fast.command - slow.command) / robot.u_max).max() <= 1e-9


SLOW_NMPC = {"nmpc", "nmpc_sqp", "nmpc_fatrop"}  # 35-50 s each (exact Hessians, SQP): -m slow


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_NMPC else n for n in CONTROLLERS]
)
def test_fallback_gives_the_same_closed_loop(robot, monkeypatch, straight_reference, name):
    """Every shipped controller config, from a 3 cm / 2° offset, 1 s of closed loop (two
    steps of the NMPCs, built once: ~1-4 s a step, and their own prediction is CasADi's
    whichever backend the plant uses): the same run to 1e-9 of each quantity's scale. The
    plant is the same bit for bit; the LTV-MPCs' condensing is C on one side and numpy on
    the other, equal to rounding, which the QP's conditioning (~5e6) lifts to ~1e-10 of
    the commands and, near the end of the cut reference (the horizon then reaches its
    jump to rest), to 1e-9 rad/s on a wrist speed (3e-10 of its limit)."""
    nmpc = name.startswith("nmpc")
    ref = truncated(straight_reference, 0.04 if nmpc else 1.0)
    cfg = load_simulate_config(None, name, [], None)
    controller = make_controller(robot, cfg) if nmpc else None
    fast = _run(robot, ref, cfg, "compiled", monkeypatch, controller)
    slow = _run(robot, ref, cfg, "casadi", monkeypatch, controller)
    _assert_same_run(robot, fast, slow)
    if nmpc:  # the same arithmetic on both sides
        np.testing.assert_array_equal(fast.command, slow.command)


def test_pinocchio_path_gives_the_same_closed_loop(robot, monkeypatch, straight_reference):
    """The independent implementation, on the default controller: the same run to 1e-9."""
    ref = truncated(straight_reference, 1.0)
    cfg = load_simulate_config(None, "ltv_mpc", [], None)
    fast = _run(robot, ref, cfg, "compiled", monkeypatch)
    slow = _run(robot, ref, cfg, "pinocchio", monkeypatch)
    _assert_same_run(robot, fast, slow)


def test_no_compiler_falls_back_with_one_notice(robot, monkeypatch, capsys):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setattr(compiled, "_LOADED", {})
    compiled.notice.cache_clear()
    first, second = Plant(robot), Plant(robot)
    assert isinstance(first.generated, VirtualDynamics) and second.generated is first.generated
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no C compiler found" in err[0] and "virtual machine" in err[0]
    monkeypatch.setenv("MMTRACK_BACKEND", "compiled")
    with pytest.raises(ConfigError, match="no C compiler"):
        Plant(robot)


def test_a_failing_compiler_falls_back(robot, monkeypatch, tmp_path, capsys):
    fake = tmp_path / "cc"
    fake.write_text("#!/bin/sh\necho 'cc: internal error' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setenv("CC", str(fake))
    monkeypatch.setenv("MMTRACK_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(compiled, "_LOADED", {})
    compiled.notice.cache_clear()
    assert isinstance(Plant(robot).generated, VirtualDynamics)
    err = capsys.readouterr().err
    assert "exited with 3: cc: internal error" in err
    assert not (tmp_path / "cache").exists() or not any((tmp_path / "cache").iterdir())


def test_cache_is_reused_and_keyed_by_structure(robot, monkeypatch, tmp_path):
    monkeypatch.setenv("MMTRACK_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compiled, "_LOADED", {})
    dynamics = compiled.load(robot)
    assert dynamics is not None
    built = sorted(tmp_path.iterdir())
    assert [p.suffix for p in built] == [".so"]  # one library, no partial files
    mtime = built[0].stat().st_mtime_ns
    monkeypatch.setattr(compiled, "_LOADED", {})
    assert compiled.load(robot) is not None
    assert sorted(tmp_path.iterdir()) == built and built[0].stat().st_mtime_ns == mtime
    assert compiled.structure_key(load_robot("smb_ur5").model) == compiled.structure_key(
        robot.model
    )


def test_another_arm_compiles_its_own_library(robot, monkeypatch, tmp_path):
    """A 7-joint arm (its own structure, its own library) matches its Python path."""
    arm7 = load_robot(str(make_7dof(tmp_path)))
    assert compiled.structure_key(arm7.model) != compiled.structure_key(robot.model)
    fast, slow = Plant(arm7), python_plant(arm7, monkeypatch)
    assert fast.generated is not None and fast.generated.nx == 19
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, u = random_point(rng, n=7)
        for a, b in zip(fast.advance_sampled(x, u, 0.02), slow.advance_sampled(x, u, 0.02)):
            np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11)
        _, A, B = linearize.rk4_step_jacobians(fast, x, u, 0.02)
        _, A2, B2 = linearize.rk4_step_jacobians(slow, x, u, 0.02)
        np.testing.assert_allclose(A, A2, rtol=1e-9, atol=1e-9 * np.abs(A2).max())
        np.testing.assert_allclose(B, B2, rtol=1e-9, atol=1e-9 * np.abs(B2).max())


def test_backend_value_is_checked(monkeypatch):
    monkeypatch.setenv("MMTRACK_BACKEND", "gpu")
    with pytest.raises(ConfigError, match="MMTRACK_BACKEND must be one of"):
        compiled.backend()


def test_an_unwritable_cache_falls_back(robot, monkeypatch, tmp_path, capsys):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    monkeypatch.setenv("MMTRACK_CACHE_DIR", str(blocker / "cache"))
    monkeypatch.setattr(compiled, "_LOADED", {})
    compiled.notice.cache_clear()
    assert isinstance(Plant(robot).generated, VirtualDynamics)
    assert "cannot write the cache" in capsys.readouterr().err
    assert blocker.read_text() == "x"


def test_cli_without_compiler_notes_once_and_runs(monkeypatch, tmp_path):
    """``mmtrack simulate`` on a machine without a C compiler: one line, then the same run."""
    from typer.testing import CliRunner

    from mmtrack.cli.app import app

    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setattr(compiled, "_LOADED", {})
    compiled.notice.cache_clear()
    plan = str(ROOT / "trajectories" / "straight_pass.yaml")
    result = CliRunner().invoke(app, ["simulate", plan, "-o", str(tmp_path / "r.h5"), "-q"])
    assert result.exit_code == 0, result.output
    notices = [line for line in result.stderr.splitlines() if "C compiler" in line]
    assert notices == [f"mmtrack: no C compiler found (/nonexistent/cc); {compiled.FALLBACK}"]
    monkeypatch.setenv("MMTRACK_BACKEND", "compiled")
    result = CliRunner().invoke(app, ["simulate", plan, "-o", str(tmp_path / "s.h5"), "-q"])
    assert result.exit_code == 3 and "MMTRACK_BACKEND=compiled, but no C compiler" in result.stderr
    assert "Traceback" not in result.output and not (tmp_path / "s.h5").exists()
