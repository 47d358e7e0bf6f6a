"""The kinodynamic plant: kinematic unicycle base, torque-driven arm coupled to the base motion.

State ``x = (x, y, θ, v, ω, q, q̇)`` (5 + 2n) [m, m, rad, m/s, rad/s, rad, rad/s];
input ``u = (v̇, ω̇, τ)`` (2 + n) [m/s², rad/s², N m]. The base twist follows the
commanded base acceleration (a double integrator per channel, the way a
velocity-controlled base with an acceleration-limited trajectory generator
behaves); its lateral velocity is zero by construction. The arm obeys the
arm rows of the whole-body equations with the base acceleration imposed:

    M_qq q̈ = τ − M_qb a_b − h_q(ξ, ξ̇),     a_b = (v̇, 0, ω̇)

(docs/controllers.md). Pinocchio computes ``M`` (CRBA) and the
bias ``M_qb a_b + h_q`` (RNEA with ``q̈ = 0``). Integration is classical RK4
at ``dt`` under a zero-order hold of the input; inputs are saturated at the
actuator limits before they act.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

import numpy as np
import pinocchio as pin
from pydantic import Field
from scipy.linalg.lapack import dpotrf, dpotrs

from mmtrack.config import ConfigModel
from mmtrack.model import compiled
from mmtrack.model.rk4 import rk4
from mmtrack.model.robot import RobotModel
from mmtrack.model.state import StateLayout

__all__ = ["Plant", "PlantConfig", "kinetic_energy", "pinocchio_rate", "rk4", "rk4_substeps"]


class PlantConfig(ConfigModel):
    """Integrator options.

    Attributes
    ----------
    dt : integration step [s] (1 kHz default; at least 10 µs: finer steps only add work,
        the RK4 error at 1 kHz is already far below the tracking errors)
    saturate : clip torques and base accelerations at their limits
    """

    dt: Annotated[float, Field(ge=1e-5)] = 0.001
    saturate: bool = True


def _scaled_arm(model: pin.Model, mass_scale: float, inertia_scale: float) -> pin.Model:
    """A copy of ``model`` with the arm links' masses and rotational inertias scaled."""
    scaled = pin.Model(model)
    for j in range(2, scaled.njoints):  # arm joints (0: universe, 1: planar base)
        inertia = scaled.inertias[j]
        scaled.inertias[j] = pin.Inertia(
            inertia.mass * mass_scale, inertia.lever, inertia.inertia * inertia_scale
        )
    return scaled


class Plant:
    """Simulated mobile manipulator.

    Parameters
    ----------
    robot
        Model of the robot; the plant works on its own copy of the pinocchio model.
    config
        Integrator options.
    slip_longitudinal, slip_lateral_gain
        Skid-steer slip: ground speed ``(1 − s) v`` and sideways velocity
        ``gain · v · ω`` [m/s]. Zero (the ideal unicycle) by default; the
        linearization in :mod:`mmtrack.control.linearize` assumes no slip.
    mass_scale, inertia_scale
        Model mismatch: arm link masses and rotational inertias scaled.
    """

    def __init__(
        self,
        robot: RobotModel,
        config: PlantConfig | None = None,
        slip_longitudinal: float = 0.0,
        slip_lateral_gain: float = 0.0,
        mass_scale: float = 1.0,
        inertia_scale: float = 1.0,
    ) -> None:
        self.robot = robot
        self.config = config or PlantConfig()
        self.layout = StateLayout(robot.n_arm)
        self.u_max = robot.u_max
        # the plant's own pinocchio model (scaled inertias, payload attached) and its data
        self.pinocchio_model = _scaled_arm(robot.model, mass_scale, inertia_scale)
        self._nominal_inertias = [pin.Inertia(i) for i in self.pinocchio_model.inertias]
        self.payload = (0.0, 0.0)  # (mass [kg], rotational inertia [kg m²]) carried
        self.pinocchio_data = self.pinocchio_model.createData()
        self.slip = (slip_longitudinal, slip_lateral_gain)
        nv = robot.model.nv
        self._q_full = np.zeros(robot.model.nq)
        self._v_full = np.zeros(nv)
        self._a_full = np.zeros(nv)
        # the generated dynamics (compiled C or its CasADi twin; None: pinocchio) and their
        # parameters
        self.generated = compiled.load(robot)
        self._parameters: np.ndarray | None = None

    @property
    def parameters(self) -> np.ndarray:
        """Parameters of the generated dynamics: slip, link inertias (payload included)."""
        if self._parameters is None:
            self._parameters = compiled.parameters(self.pinocchio_model, self.slip)
        return self._parameters

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """Input clipped at the actuator limits (if enabled)."""
        return np.clip(u, -self.u_max, self.u_max) if self.config.saturate else u

    def whole_body(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pinocchio configuration, velocity and (arm-free) acceleration of ``(x, u)``: the
        plant's own work arrays, valid until the next call (slip included)."""
        L = self.layout
        q_full, v_full, a_full = self._q_full, self._v_full, self._a_full
        q_full[0], q_full[1] = x[0], x[1]
        q_full[2], q_full[3] = np.cos(x[2]), np.sin(x[2])
        q_full[4:] = x[L.q]
        slip, gain = self.slip
        v_full[0], v_full[1], v_full[2] = (1.0 - slip) * x[3], gain * x[3] * x[4], x[4]
        v_full[3:] = x[L.qd]
        a_full[0], a_full[1], a_full[2] = (
            (1.0 - slip) * u[0],
            gain * (u[0] * x[4] + x[3] * u[1]),
            u[1],
        )
        return q_full, v_full, a_full

    def set_payload(self, mass: float, radius: float = 0.05) -> None:
        """Attach a solid sphere of ``mass`` [kg] at the end-effector frame (0 releases it)."""
        self.set_payload_inertia(mass, 0.4 * mass * radius**2)

    def set_payload_inertia(self, mass: float, rotational: float) -> None:
        """Attach a payload of ``mass`` [kg] centred at the end-effector frame with the
        isotropic rotational inertia ``rotational`` [kg m²] about its centre."""
        self.payload = (mass, rotational)
        self._parameters = None
        frame = self.pinocchio_model.frames[self.robot.ee_frame_id]
        joint = frame.parentJoint
        self.pinocchio_model.inertias[joint] = pin.Inertia(self._nominal_inertias[joint])
        if mass > 0 or rotational > 0:
            payload = pin.Inertia(mass, frame.placement.translation, np.eye(3) * rotational)
            self.pinocchio_model.inertias[joint] = self.pinocchio_model.inertias[joint] + payload

    def arm_factor(self, q_full: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Whole-body ``M`` (CRBA, upper triangle) and the Cholesky factor of ``M_qq``."""
        M = pin.crba(self.pinocchio_model, self.pinocchio_data, q_full)
        factor, info = dpotrf(M[3:, 3:], lower=0, clean=0)
        if info != 0:
            raise np.linalg.LinAlgError("arm mass matrix is not positive definite")
        return M, factor

    def arm_torque(
        self, x: np.ndarray, base_acceleration: np.ndarray, qdd: np.ndarray
    ) -> np.ndarray:
        """Arm torques [N m] that give joint accelerations ``qdd`` [rad/s²] in state ``x``
        under base accelerations ``(v̇, ω̇)`` (inverse dynamics of this plant's model)."""
        u = np.concatenate((base_acceleration, np.zeros(self.layout.n)))
        q_full, v_full, a_full = self.whole_body(x, u)
        a_full[3:] = qdd
        return pin.rnea(self.pinocchio_model, self.pinocchio_data, q_full, v_full, a_full)[
            3:
        ].copy()

    def arm_acceleration(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``q̈`` from the partitioned arm equation [rad/s²]."""
        q_full, v_full, a_full = self.whole_body(x, u)
        a_full[3:] = 0.0
        bias = pin.rnea(self.pinocchio_model, self.pinocchio_data, q_full, v_full, a_full)[3:]
        _, factor = self.arm_factor(q_full)
        return dpotrs(factor, u[self.layout.tau] - bias, lower=0)[0]

    def derivative(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Continuous-time ``ẋ = f(x, u)`` (no saturation here)."""
        if self.generated is not None:
            return self.generated.derivative(x, u, self.parameters)
        return pinocchio_rate(self, x, u)

    def rk4(self, x: np.ndarray, u: np.ndarray, h: float) -> np.ndarray:
        """One classical Runge–Kutta step of length ``h`` [s] with ``u`` held."""
        if self.generated is not None:
            return self.generated.advance(x, u, self.parameters, h, 1)[0]
        return rk4(lambda z: self.derivative(z, u), x, h)

    def advance(self, x: np.ndarray, u: np.ndarray, duration: float) -> np.ndarray:
        """Integrate over ``duration`` [s] under a zero-order hold of the saturated ``u``."""
        return self.advance_sampled(x, u, duration)[0]

    def advance_sampled(
        self, x: np.ndarray, u: np.ndarray, duration: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`advance`, also returning the state at the start of every substep and its rate
        ``ẋ`` there (P, nx) each, P = ``duration / dt`` (the rates RK4 computes anyway)."""
        u = self.saturate(np.asarray(u, dtype=float))
        steps = max(1, round(duration / self.config.dt))
        h = duration / steps
        if self.generated is not None:
            return self.generated.advance(x, u, self.parameters, h, steps)
        return rk4_substeps(lambda z: pinocchio_rate(self, z, u), x, h, steps)


def rk4_substeps(
    f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float, steps: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``steps`` RK4 steps of ``ẋ = f(x)``: the final state, the state at the start of every
    step and its rate there, (steps, nx) each."""
    states, rates = np.empty((steps, x.size)), np.empty((steps, x.size))
    for i in range(steps):
        states[i], rates[i] = x, f(x)
        x = rk4(f, x, h, rates[i])
    return x, states, rates


def pinocchio_rate(plant: Plant, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``ẋ = f(x, u)`` of ``plant`` through pinocchio (CRBA + RNEA): the independent
    implementation the generated dynamics are tested against."""
    L = plant.layout
    xdot = np.empty(L.nx)
    theta, v, omega = x[2], x[3], x[4]
    slip, gain = plant.slip
    ground, lateral = (1.0 - slip) * v, gain * v * omega
    c, s = np.cos(theta), np.sin(theta)
    xdot[0] = ground * c - lateral * s
    xdot[1] = ground * s + lateral * c
    xdot[2] = omega
    xdot[3], xdot[4] = u[0], u[1]
    xdot[L.q] = x[L.qd]
    xdot[L.qd] = plant.arm_acceleration(x, u)
    return xdot


def kinetic_energy(plant: Plant, x: np.ndarray) -> float:
    """Whole-body kinetic energy [J] of ``plant`` in state ``x`` (base moving as a unicycle)."""
    q_full, v_full, _ = plant.whole_body(x, np.zeros(plant.layout.nu))
    return float(
        pin.computeKineticEnergy(plant.pinocchio_model, plant.pinocchio_data, q_full, v_full)
    )
