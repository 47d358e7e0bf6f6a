"""Options of the MPC tracking problem, its solvers and its layers (``mpc:`` in
``configs/controllers/ltv_mpc.yaml``; SI units)."""

from __future__ import annotations

from typing import Self

from pydantic import Field, model_validator

from mmtrack.config import ConfigModel, NonNegative, Positive
from mmtrack.control.basis import BASES


class MPCWeights(ConfigModel):
    """Stage-cost weights (SI units: per m², per rad², per (m/s)², per (N m)², …).

    ``grasp_factor`` multiplies the end-effector weights inside the grasp and
    place windows.
    """

    ee_position: NonNegative = 1e5
    ee_orientation: NonNegative = 1e3
    grasp_factor: NonNegative = 10.0
    base_position: NonNegative = 1e2
    base_heading: NonNegative = 1e2
    base_twist: NonNegative = 1.0
    joint_position: NonNegative = 1.0
    joint_velocity: NonNegative = 0.1
    base_acceleration: NonNegative = 1.0
    torque: NonNegative = 1e-2
    base_acceleration_rate: NonNegative = 0.1
    torque_rate: NonNegative = 1e-3


JERK_ROWS = ("none", "base", "all")
"""Which input channels the LTV-MPC's rate rows bound by the robot's jerk limits
(:mod:`mmtrack.control.input_rate`)."""

MAX_HORIZON = 500
"""Longest horizon [periods] (10 s at 50 Hz): the condensed QP is O(horizon²) in memory."""


class MPCConfig(ConfigModel):
    """LTV-MPC options (see ``configs/controllers/ltv_mpc.yaml``)."""

    horizon: int = 40
    basis: str = "linear"
    basis_size: int = 4
    laguerre_pole: float = 0.9
    knot_growth: float = 1.0
    avoid_basis_size: int | None = None
    weight_growth: float = 1.05
    linearize_about: str = "reference"
    solver: str = "daqp"
    slack_weight: Positive = 1e4
    slack_linear: NonNegative = 1e7
    constraint_screen: float = 0.5
    state_margin: float = 0.015
    disturbance_gain: float = 0.2
    obstacle_margin: float = 0.10
    obstacle_activation: float = 0.5
    clearance_rows_per_stage: int = 6
    stop_horizon: float = 0.3
    avoid_about_prediction: bool = False
    speed_governor: bool = True
    avoid_speed_fraction: float = 0.8
    jerk_rows: str = "base"
    estimate_payload: bool = True
    payload_tolerance: float = 0.1
    payload_radius: float = Field(default=0.05, ge=0.0, le=0.5)
    feedforward_effort: float | None = Field(default=0.01, gt=0.0)
    weights: MPCWeights = Field(default_factory=MPCWeights)

    @model_validator(mode="after")
    def _check(self) -> Self:
        if not 1 <= self.horizon <= MAX_HORIZON:
            raise ValueError(f"horizon must be in 1..{MAX_HORIZON}")
        if self.basis not in BASES:
            raise ValueError(f"basis must be one of {', '.join(BASES)}")
        if self.basis != "identity" and not 1 <= self.basis_size <= self.horizon:
            raise ValueError(f"basis_size must be in 1..horizon ({self.horizon})")
        if self.knot_growth <= 0:
            raise ValueError("knot_growth must be positive")
        if self.avoid_basis_size is not None:
            if self.basis == "identity":
                raise ValueError("avoid_basis_size needs a parametrized basis, not identity")
            if not 1 <= self.avoid_basis_size <= self.horizon:
                raise ValueError(f"avoid_basis_size must be in 1..horizon ({self.horizon})")
        if self.weight_growth < 1.0:
            raise ValueError("weight_growth must be >= 1 (non-decreasing weights)")
        if self.linearize_about not in ("reference", "prediction"):
            raise ValueError("linearize_about must be 'reference' or 'prediction'")
        if not 0.0 <= self.constraint_screen < 1.0:
            raise ValueError("constraint_screen must be in [0, 1)")
        if not 0.0 <= self.state_margin < 0.5:
            raise ValueError("state_margin must be in [0, 0.5)")
        if not 0.0 <= self.disturbance_gain <= 1.0:
            raise ValueError("disturbance_gain must be in [0, 1]")
        if self.obstacle_margin < 0 or self.obstacle_activation <= self.obstacle_margin:
            raise ValueError("need 0 <= obstacle_margin < obstacle_activation")
        if not 1 <= self.clearance_rows_per_stage <= 100:
            raise ValueError("clearance_rows_per_stage must be in 1..100")
        if not 0.0 < self.avoid_speed_fraction <= 1.0:
            raise ValueError("avoid_speed_fraction must be in (0, 1]")
        if self.jerk_rows not in JERK_ROWS:
            raise ValueError(f"jerk_rows must be one of {', '.join(JERK_ROWS)}")
        if self.payload_tolerance <= 0:
            raise ValueError("payload_tolerance must be positive")
        return self


NLP_SOLVERS = ("ipopt", "sqpmethod", "fatrop", "rti")


class NMPCConfig(ConfigModel):
    """NMPC solver options (the problem itself is configured under ``mpc:``).

    Attributes
    ----------
    solver : ``ipopt`` (interior point), ``sqpmethod`` (SQP with a QP solver), ``fatrop``
        (interior point exploiting the stage structure) — each converged every step — or
        ``rti`` (real-time iteration: one Gauss–Newton SQP step a step, its QP solved by
        HPIPM; :mod:`mmtrack.control.solvers.rti`)
    hessian : ``exact`` (Lagrangian Hessian, second derivatives of the dynamics) or
        ``gauss_newton`` (the cost's Hessian only: exact for the quadratic cost, drops the
        dynamics' curvature; cheap and positive semi-definite)
    qp_solver : QP solver of ``sqpmethod`` (a CasADi conic plugin: daqp, qrqp, osqp, …)
    max_iterations : NLP iterations per control step (``rti``: QP iterations)
    tolerance : NLP convergence tolerance (``rti``: the QP's)
    """

    solver: str = "ipopt"
    hessian: str = "exact"
    qp_solver: str = "daqp"
    max_iterations: int = 50
    tolerance: float = 1e-6

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.solver not in NLP_SOLVERS:
            raise ValueError(f"nmpc.solver must be one of {', '.join(NLP_SOLVERS)}")
        if self.hessian not in ("exact", "gauss_newton"):
            raise ValueError("nmpc.hessian must be 'exact' or 'gauss_newton'")
        if self.solver == "rti" and self.hessian != "gauss_newton":
            raise ValueError("nmpc.solver 'rti' takes nmpc.hessian: gauss_newton")
        if not 1 <= self.max_iterations <= 10_000 or self.tolerance <= 0:
            raise ValueError("nmpc.max_iterations must be in 1..10000 and nmpc.tolerance > 0")
        return self
