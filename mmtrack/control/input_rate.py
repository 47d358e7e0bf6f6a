"""Soft input-rate rows of the LTV-MPC: the robot's jerk limits on the commanded motion.

The QP's inputs are corrections in acceleration coordinates ``δũ = (δv̇, δω̇, δq̈)``
(:func:`mmtrack.control.tables.input_map`), so the commanded accelerations are
``a_i = a_ref,i + δũ_i`` to first order, and their change over one period is bounded by
the jerk limits ``j`` (``base_v_ddot``, ``base_omega_ddot``, ``joint_jerk``):

    −j dt − Δa_ref,i  ≤  δũ_i − δũ_{i−1}  ≤  j dt − Δa_ref,i,     i = 0 … N − 1,

with ``δũ_{−1}`` the correction applied last. With ``δŨ = Φ θ`` the left side is
``(Φ_i − Φ_{i−1}) θ``; bases with fewer functions than stages repeat the same row over
many stages (the hat basis: one per knot interval), so identical rows are merged with their
tightest bounds: 4–7 rows per channel instead of ``N``. The rows are scaled to fractions
of the limit and share one slack (the reference itself is jerk-limited, so zero
correction satisfies them; a recovery may have to exceed them).

By default (``mpc.jerk_rows: base``) only the base's ``v̇, ω̇`` commands are bounded. The
joint rows (``all``) hold the arm's jerk in a 5 cm / 5° recovery at 1.25× its limit
instead of 4.5×, but with measurement noise they fight the corrections the noise forces
(``noise_delay``: grasp max 1.8 → 7.1 mm on the straight plan, the tool speed exceeded on
two plans; ``benchmarks/bench_jerk.py``); that needs a state estimator first.
"""

from __future__ import annotations

import numpy as np

from mmtrack.control.config import MPCConfig
from mmtrack.control.problem import TrackingProblem
from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import Reference


def jerk_limits(robot: RobotModel) -> np.ndarray:
    """Jerk limit of each input channel ``(v̈, ω̈, q⃛)`` [m/s³, rad/s³]; inf where the robot
    file has none."""
    lim, n = robot.limits, robot.n_arm
    base = [np.inf if j is None else j for j in (lim.base_v_ddot, lim.base_omega_ddot)]
    arm = [np.inf] * n if lim.joint_jerk is None else list(lim.joint_jerk)
    return np.array(base + arm, dtype=float)


def input_rate_rows(
    problem: TrackingProblem, scalar: np.ndarray, config: MPCConfig, S: np.ndarray
) -> InputRateRows | None:
    """The rows ``config.jerk_rows`` asks for along ``problem``'s reference, or None. ``S``
    (K, nu, nu): the input maps along it, which carry the problem's feedforward correction
    (:mod:`mmtrack.control.feedforward`) into acceleration coordinates: the rows bound the
    commands about the inputs the MPC starts from."""
    if config.jerk_rows == "none":
        return None
    arm = config.jerk_rows == "all"
    shift = np.linalg.solve(S, problem.correction[..., None])[..., 0]
    return InputRateRows(
        problem.robot, problem.reference, scalar, config.state_margin, arm, shift, S
    )


class InputRateRows:
    """The merged rate rows of one basis along one reference.

    Parameters
    ----------
    robot, reference : the jerk limits and the reference accelerations (held at rest past
        the end, ``horizon`` samples)
    scalar : (N, p) basis of one channel (:func:`mmtrack.control.basis.scalar_basis`)
    margin : fraction of each limit kept in reserve (the controller's ``state_margin``)
    arm : bound the joint jerks too, not only the base's (``mpc.jerk_rows: all``)
    shift : (K + N + 1, nu) or None, added to the reference accelerations (a feedforward
        correction in acceleration coordinates)
    S : (K + N + 1, nu, nu) the input maps along the reference (the last input's correction
        enters in acceleration coordinates), or None: the identity
    """

    def __init__(
        self,
        robot: RobotModel,
        reference: Reference,
        scalar: np.ndarray,
        margin: float,
        arm: bool = True,
        shift: np.ndarray | None = None,
        S: np.ndarray | None = None,
    ) -> None:
        N, p = scalar.shape
        self.S_inverse = None if S is None else np.linalg.inv(S)
        self.dt, self.horizon = reference.dt, N
        a = np.column_stack((reference.v_dot, reference.omega_dot, reference.qdd))
        self.a_ref = np.vstack((a, np.zeros((N + 1, a.shape[1]))))
        if shift is not None:
            self.a_ref = self.a_ref + shift
        nu = a.shape[1]
        step = (1.0 - margin) * jerk_limits(robot) * self.dt  # largest change per period
        if not arm:
            step[2:] = np.inf
        self.channels = np.flatnonzero(np.isfinite(step))
        self.step = step[self.channels]
        D = np.diff(scalar, axis=0, prepend=0.0)  # row i: Φ_i − Φ_{i−1} (Φ_{−1} = 0)
        unique, group = np.unique(np.round(D[1:], 12), axis=0, return_inverse=True)
        group = np.concatenate(([0], 1 + group.ravel()))  # stage 0 on its own
        # the stages grouped, for the tightest bound of each group by one reduceat
        self.order = np.argsort(group, kind="stable")
        self.starts = np.flatnonzero(np.diff(group[self.order], prepend=-1))
        rows = np.vstack((D[:1], unique))  # (G, p)
        # coefficient of channel c in group g on θ (stacked by basis function)
        coeff = np.einsum("gp,cd->gcpd", rows, np.eye(nu)).reshape(len(rows), nu, p * nu)
        self.coeff = coeff[:, self.channels] / self.step[None, :, None]
        # Δa_ref of every sample (from the one before; 0 at the first) in fractions of the step
        a = self.a_ref[:, self.channels]
        self.change = np.diff(a, axis=0, prepend=a[:1]) / self.step

    def rows(self, k: int, du_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(coefficient, lower, upper)`` of the horizon from reference sample ``k``, given
        the deviation ``du_prev`` (nu,) of the input applied last, at sample ``max(k − 1, 0)``
        (the first stage's rate is measured from that correction, in acceleration
        coordinates); None for a robot without jerk limits."""
        if not self.channels.size:
            return None
        # lower_i = −1 − Δa_i / step (+ the last correction's at i = 0), upper_i = 1 − …; the
        # tightest of each group: −1 − its smallest change, 1 − its largest (stage 0 alone)
        change = self.change[k : k + self.horizon][self.order]
        lo = -1.0 - np.minimum.reduceat(change, self.starts, axis=0)
        hi = 1.0 - np.maximum.reduceat(change, self.starts, axis=0)
        if self.S_inverse is not None:
            du_prev = self.S_inverse[max(k - 1, 0)] @ du_prev
        previous = du_prev[self.channels] / self.step
        lo[0] += previous
        hi[0] += previous
        return self.coeff.reshape(-1, self.coeff.shape[2]), lo.ravel(), hi.ravel()
