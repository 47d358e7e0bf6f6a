"""The LTV-MPC's input-bound screening: the QP keeps only the hard input bounds that may
bind and adds any the solution violates, so the closed loop is the one with every bound."""

import numpy as np

from mmtrack.control.factory import ltv_mpc
from mmtrack.control.qp import QPSolver
from mmtrack.control.solvers.ltv_qp import LTVQPSolver
from mmtrack.sim.loop import InitialOffset, simulate
from mmtrack.sim.plant import Plant

from .test_simulate import truncated


def test_screened_bounds_give_the_full_qps_closed_loop(robot, shipped_reference, monkeypatch):
    """A 5 cm / 5° recovery saturates inputs the reference leaves far from their bounds:
    bounds screened out get violated, added and solved again; the commands are those of the
    QP holding every bound, and no command leaves the bounds."""
    ref = truncated(shipped_reference("straight_pass.yaml"), 1.5)
    offset = InitialOffset(0.05, 0.0, np.radians(5))
    solves: list[int] = []
    solve = QPSolver.solve
    monkeypatch.setattr(
        QPSolver, "solve", lambda self, qp: solves.append(len(qp.lb)) or solve(self, qp)
    )
    screened = simulate(robot, Plant(robot), ref, ltv_mpc(robot), offset)
    steps = len(screened.t) - 1
    reset = LTVQPSolver.reset

    def keep_every_bound(self, problem):
        reset(self, problem)
        self.bounds.near[:] = True

    monkeypatch.setattr(LTVQPSolver, "reset", keep_every_bound)
    screened_solves = len(solves)
    full = simulate(robot, Plant(robot), ref, ltv_mpc(robot), offset)
    assert screened_solves > steps  # some screened-out bound was violated and added
    assert max(solves[:screened_solves]) < min(solves[screened_solves:])  # fewer rows
    np.testing.assert_allclose(screened.state, full.state, rtol=1e-7, atol=1e-7)
    assert (np.abs(screened.command - full.command) / robot.u_max).max() <= 1e-6
    assert (np.abs(screened.command) <= robot.u_max * (1 + 1e-9)).all()
