"""The LTV-MPC's hard input bounds, screened: the QP holds only those that may bind.

Of the ``N nu`` bounds ``du_lb ≤ δU ≤ du_ub`` (320 for the UR5 over 40 stages) a horizon
keeps those where the reference input or the last plan uses at least
``mpc.constraint_screen`` of the range. Every solution is checked against all of them: one
it violates (by more than ``TOLERANCE`` of the bound) is added and the QP solved again, so
the result is the full QP's — the solution of a relaxation that satisfies every bound — with
~100 rows instead of ~410 on the shipped plans (DAQP's setup is linear in the rows).
"""

from __future__ import annotations

import numpy as np

from mmtrack.control.condense import SLACKS, Condensed, LTVProblem
from mmtrack.control.qp import QPResult, QPSolver

TOLERANCE = 1e-9  # of the bound: a screened-out bound violated by more is added


class InputBoundScreen:
    """The screen along one reference: its inputs ``U`` (K, nu) and bounds ``u_max`` (nu,)."""

    def __init__(self, U: np.ndarray, u_max: np.ndarray, screen: float, horizon: int) -> None:
        self.level = screen * u_max
        self.near = np.abs(U) >= self.level  # where the reference itself uses the range
        self.tolerance = np.tile(TOLERANCE * u_max, horizon)

    def solve(
        self, qp: QPSolver, prob: LTVProblem, condensed: Condensed, planned: np.ndarray, k: int
    ) -> tuple[QPResult, np.ndarray | None]:
        """The QP of ``prob`` (the horizon from sample ``k``; ``planned`` (N, nu): the last
        plan's inputs there) with the bounds that may bind, and those its solution violates;
        its result and the solution's input deviations ``δU = Φ θ`` (N nu; None on a failure)."""
        N = len(planned)
        keep = (self.near[k : k + N] | (np.abs(planned) >= self.level)).ravel()
        while True:
            result = qp.solve(condensed.qp(prob, np.flatnonzero(keep)))
            if not result.ok:
                return result, None
            du = prob.Phi @ result.z[:-SLACKS]
            violated = (du > prob.du_ub.ravel() + self.tolerance) | (
                du < prob.du_lb.ravel() - self.tolerance
            )
            if not (violated & ~keep).any():
                return result, du
            keep = keep | violated
