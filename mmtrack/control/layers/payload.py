"""Online estimate of a grasped payload the controller was not told about.

While the gripper holds a part (the plan says when it closes and opens), the arm
carries an unknown mass ``m`` [kg] centred at the end-effector frame with an
unknown isotropic rotational inertia ``J`` [kg m²] about its centre. Inverse
dynamics is linear in both, so over one control period (torque held, state
measured at both ends)

    τ − τ_nominal(x̄, q̈̄) = Y(x̄, q̈̄) θ,   θ = (m, J),   x̄ = mid-period state,
    q̈̄ = Δq̇ / Δt,

with ``Y = ∂τ/∂θ`` from :func:`payload_regressor`. (In joint
accelerations the effect is far from linear: on the wrist joints a 3 kg part
outweighs the links' own inertia, and a one-step linearization there finds 0.5 of
3 kg.) A recursive least-squares filter with exponential forgetting turns the
residuals into ``θ̂``, less the residual the model already had before the gripper
closed (model mismatch is not payload: a running average of the torque residual
while the gripper is open, frozen while it holds). The controller's model carries
``θ̂`` projected onto physical values (``0 ≤ m ≤ max_mass``, ``0 ≤ J ≤ m ρ²`` with a
radius of gyration ρ ≤ 0.2 m) while the filter itself stays unconstrained (clipping
inside the filter stalls it when a transient estimate leaves the box). Gravity alone
excites ``m``.

The controller's model takes the estimated mass as a solid sphere of ``mpc.payload_radius``
(:class:`GraspedPayload`): ``J`` is estimated so that rotational residuals do not bias ``m``,
but with a model that is wrong elsewhere (``mismatch``: links 10 % heavier) its estimate is
the mismatch seen on the light wrist, and carrying it made wrist 3 oscillate at up to 25×
its speed limit. Carrying no rotational inertia at all makes the model's wrist 3 ten times
lighter than a 3 kg part makes it, and the wrist swings at 82–100 % of its speed limit
(``payload`` on every plan, ``realistic``); a nominal radius of 3–8 cm brings it to
22–33 %, the EE errors unchanged.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pinocchio as pin

from mmtrack.model.robot import RobotModel
from mmtrack.model.trajectory import Reference
from mmtrack.sim.plant import Plant, PlantConfig

GYRATION_MAX = 0.2  # m, largest radius of gyration of a graspable part


def payload_regressor(
    plant: Plant, x: np.ndarray, u: np.ndarray, qdd: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Arm torques [N m] of the motion ``(x, u, q̈)`` on ``plant``'s model (as
    :meth:`Plant.arm_torque`) and their regressor ``∂τ/∂(m, J)`` (n, 2): the torques a payload adds per kg of mass at the
    end-effector frame and per kg m² of isotropic rotational inertia about it (inverse
    dynamics is linear in the inertial parameters).

    Pinocchio's body regressor of the end-effector frame (the wrench per inertial
    parameter, after the RNEA pass) mapped to the joints through the frame Jacobian.
    """
    q_full, v_full, a_full = plant.whole_body(x, u)
    a_full[3:] = qdd
    model, data = plant.pinocchio_model, plant.pinocchio_data
    frame = plant.robot.ee_frame_id
    tau = pin.rnea(model, data, q_full, v_full, a_full)[3:].copy()
    body = pin.frameBodyRegressor(model, data, frame)  # (6, 10): m, m c, I (xx xy yy xz yz zz)
    pin.computeJointJacobians(model, data, q_full)
    J = pin.getFrameJacobian(model, data, frame, pin.LOCAL)
    wrench = np.column_stack((body[:, 0], body[:, 4] + body[:, 6] + body[:, 9]))
    return tau, (J.T @ wrench)[3:]


class PayloadEstimator:
    """Recursive least squares of ``θ = (m, J)`` from the arm's torque residuals.

    In information form: ``Λ ← λ Λ + (1 − λ) Λ₀ + HᵀH / σ²``, ``b ← λ b + Hᵀ r / σ²``,
    ``θ = Λ⁻¹ b`` — exponential forgetting that relaxes towards the prior ``Λ₀`` (zero
    payload) instead of winding the covariance up when nothing excites the estimate.

    Parameters
    ----------
    robot
        The controller's model of the robot (without the payload).
    dt
        Control period [s].
    forgetting
        RLS forgetting factor per period (0.98 at 50 Hz: a memory of about 1 s).
    max_mass
        Largest mass the estimate may reach [kg].
    noise
        Standard deviation of the torque residual that is not payload [N m] (sensor
        noise through the numerical acceleration, model mismatch).
    """

    def __init__(
        self,
        robot: RobotModel,
        dt: float,
        forgetting: float = 0.98,
        max_mass: float = 10.0,
        noise: float = 1.0,
    ) -> None:
        self.model = Plant(robot, PlantConfig(saturate=False))
        self.layout = self.model.layout
        self.dt, self.forgetting, self.max_mass = dt, forgetting, max_mass
        self.noise_variance = noise**2
        self.prior = np.diag([max_mass**-2, (max_mass * GYRATION_MAX**2) ** -2])  # Λ₀
        self.baseline = np.zeros(self.layout.n)  # N m, torque residual without a payload
        self.reset()

    def reset(self) -> None:
        """Forget the payload (the gripper is open)."""
        self.theta: np.ndarray = np.zeros(2)  # the filter's unconstrained estimate
        self.information = self.prior.copy()  # Λ
        self.evidence = np.zeros(2)  # b

    @property
    def mass(self) -> float:
        """Estimated mass [kg] (physical)."""
        return float(np.clip(self.theta[0], 0.0, self.max_mass))

    @property
    def rotational(self) -> float:
        """Estimated rotational inertia about the payload's centre [kg m²] (physical)."""
        return float(np.clip(self.theta[1], 0.0, self.mass * GYRATION_MAX**2))

    def _motion(self, x_prev: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The mid-period state and the mean joint acceleration [rad/s²] of ``x_prev → x``."""
        qd = self.layout.qd
        return 0.5 * (x_prev + x), (x[qd] - x_prev[qd]) / self.dt

    def update_baseline(self, x_prev: np.ndarray, u_prev: np.ndarray, x: np.ndarray) -> None:
        """The gripper is open: average the torque residual [N m] the model has without any
        payload over the transition ``x_prev → x`` under the applied ``u_prev``."""
        x_mid, qdd = self._motion(x_prev, x)
        residual = u_prev[self.layout.tau] - self.model.arm_torque(x_mid, u_prev[:2], qdd)
        self.baseline += (1.0 - self.forgetting) * (residual - self.baseline)

    def update(self, x_prev: np.ndarray, u_prev: np.ndarray, x: np.ndarray) -> None:
        """One RLS step from the transition ``x_prev → x`` under the applied ``u_prev``."""
        x_mid, qdd = self._motion(x_prev, x)
        tau, H = payload_regressor(self.model, x_mid, u_prev, qdd)  # (n,), (n, 2)
        residual = u_prev[self.layout.tau] - tau
        lam, weight = self.forgetting, 1.0 / self.noise_variance
        self.information = lam * self.information + (1.0 - lam) * self.prior + weight * H.T @ H
        self.evidence = lam * self.evidence + weight * H.T @ (residual - self.baseline)
        self.theta = np.linalg.solve(self.information, self.evidence)


class GraspedPayload:
    """The payload the controller's model carries while the gripper holds the part.

    The plan says when the gripper holds it: from the end of the grasp window (the
    station carries the part until then) to the end of the place window. A payload
    the controller was told about (:meth:`tell`) is used as is; otherwise it is
    estimated online and its mass handed to the model whenever the estimate has moved by
    more than ``tolerance`` [kg] from what the model carries, since every change costs a
    relinearization of the horizon; the model carries it as a solid sphere of ``radius``
    [m] (rotational inertia ``0.4 m r²``).
    """

    def __init__(
        self,
        robot: RobotModel,
        dt: float,
        holding: tuple[float, float],
        tolerance: float,
        radius: float,
    ) -> None:
        self.estimator = PayloadEstimator(robot, dt)
        self.holding, self.tolerance, self.radius = holding, tolerance, radius
        self.carried = (0.0, 0.0)  # (mass [kg], rotational inertia [kg m²]) in the model
        self.known = False
        self.updates = 0  # model changes made from the estimate

    def tell(self, mass: float, rotational: float) -> None:
        """The payload is known from now on (0: the known payload was released)."""
        self.known = mass > 0
        self.carried = (mass, rotational)
        self.estimator.reset()

    def opens(self, t: float) -> bool:
        """Whether the gripper has opened by ``t`` [s] with a payload still in the model;
        then it is out of the model from now on. Asked with the time a command will act
        (behind an actuator delay that is later than the measurement): a command that
        still holds up a released part whips the wrist."""
        if t < self.holding[1] or self.carried == (0.0, 0.0):
            return False
        self.estimator.reset()
        self.carried, self.known = (0.0, 0.0), False
        return True

    def observe(
        self, t: float, x_prev: np.ndarray, u_prev: np.ndarray, x: np.ndarray, t_prev: float
    ) -> tuple[float, float] | None:
        """Fold in the transition ``x_prev`` (at ``t_prev``) → ``x`` (at ``t`` [s]); return
        the payload ``(m, J)`` the model should carry from now on, or None to keep it."""
        start, end = self.holding
        if self.known:
            return None
        if not start <= t_prev < end:  # the gripper was open over the transition
            self.estimator.update_baseline(x_prev, u_prev, x)
        if not start <= t < end:
            return self.carried if self.opens(t) else None
        if start <= t_prev:  # the transition already carried the part
            self.estimator.update(x_prev, u_prev, x)
        m = self.estimator.mass  # the mass only: see the module docstring
        if abs(m - self.carried[0]) <= self.tolerance:
            return None
        self.carried = (m, 0.4 * m * self.radius**2)
        self.updates += 1
        return self.carried


class PayloadLayer:
    """The payload in the controller's ``model`` while the gripper holds the part: as told
    (:meth:`tell`) or, with ``estimate``, estimated online (:class:`GraspedPayload`); with
    ``release_on_open`` it leaves the model at the time a command acts after the gripper
    opened. Each method returns whether the model changed (the solver must follow)."""

    def __init__(
        self,
        model: Plant,
        robot: RobotModel,
        estimate: bool,
        release_on_open: bool,
        tolerance: float,
        radius: float = 0.0,
    ) -> None:
        self.model, self.robot = model, robot
        self.estimate, self.release_on_open, self.tolerance = estimate, release_on_open, tolerance
        self.radius = radius
        self.payload: GraspedPayload | None = None
        self._last: tuple[float, np.ndarray] | None = None  # time and state last observed

    def reset(self, reference: Reference) -> None:
        self.model.set_payload(0.0)
        self.payload = GraspedPayload(
            self.robot, reference.dt, _holding(reference), self.tolerance, self.radius
        )
        self._last = None

    def retarget(self, reference: Reference) -> None:
        """The windows of a replanned ``reference`` (what was estimated is kept)."""
        assert self.payload is not None
        self.payload.holding = _holding(reference)

    @contextmanager
    def unloaded(self) -> Iterator[Plant]:
        """The model without the payload it carries now, for what is built along a whole
        reference (its consistent inputs, as at :meth:`reset`): a replan while the part is
        held must not carry the estimate past the place, where the gripper has let go."""
        carried = self.model.payload
        if carried == (0.0, 0.0):  # nothing to take off (a reset: the model is unloaded)
            yield self.model
            return
        self.model.set_payload_inertia(0.0, 0.0)
        try:
            yield self.model
        finally:
            self.model.set_payload_inertia(*carried)

    def tell(self, mass: float, radius: float) -> bool:
        """A known payload: a solid sphere of ``mass`` [kg] and ``radius`` [m] (0: released)."""
        assert self.payload is not None
        rotational = 0.4 * mass * radius**2
        self.payload.tell(mass, rotational)
        self.model.set_payload_inertia(mass, rotational)
        return True

    def observe(self, t: float, x: np.ndarray, u_prev: np.ndarray) -> bool:
        """The *measured* state ``x`` at ``t`` [s] after ``u_prev`` acted over the last period.
        (The disturbance estimate is kept through a model change: resetting it tracked worse
        under model mismatch.)"""
        assert self.payload is not None
        changed = False
        if self.estimate and self._last is not None:
            carry = self.payload.observe(t, self._last[1], u_prev, x, self._last[0])
            if carry is not None:
                self.model.set_payload_inertia(*carry)
                changed = True
        self._last = (t, x)
        return changed

    def before_command(self, t: float) -> bool:
        """The command about to be computed acts at ``t`` [s]: drop a released payload."""
        assert self.payload is not None
        if self.release_on_open and self.payload.opens(t):
            self.model.set_payload_inertia(0.0, 0.0)
            return True
        return False


def _holding(reference: Reference) -> tuple[float, float]:
    """When the part is held [s]: from the grasp window's end to the place window's."""
    grasp, place = reference.grasp_window, reference.place_window
    return (grasp[1] if grasp else np.inf, place[1] if place else np.inf)
