"""Builds the controller a configuration names, its layers composed around its solver."""

from __future__ import annotations

import numpy as np

from mmtrack.control.classical import ClassicalConfig, ClassicalController
from mmtrack.control.config import MPCConfig, NMPCConfig
from mmtrack.control.layers.delay import DelayCompensated
from mmtrack.control.layers.estimated import Estimated
from mmtrack.control.layers.governor import SpeedGovernor
from mmtrack.control.layers.localization import PoseFilter
from mmtrack.control.layers.payload import PayloadLayer
from mmtrack.control.layers.state_filter import StateFilter, StateFilterConfig
from mmtrack.control.mpc import MPCController
from mmtrack.control.solvers.base import Solver
from mmtrack.control.solvers.fatrop import FatropSolver
from mmtrack.control.solvers.ltv_qp import LTVQPSolver
from mmtrack.control.solvers.nmpc import NMPCSolver
from mmtrack.control.solvers.rti import RTISolver
from mmtrack.model.robot import RobotModel
from mmtrack.sim.controller import Controller
from mmtrack.sim.plant import Plant, PlantConfig

CONTROLLERS = ("ltv_mpc", "nmpc", "classical")


def _with_estimate(
    robot: RobotModel, config: MPCConfig, model: Plant, solver: Solver
) -> MPCController:
    """``solver`` (one that takes the model's changes at every step) with the payload
    estimate and, if configured, the speed governor."""
    payload = PayloadLayer(
        model,
        robot,
        config.estimate_payload,
        release_on_open=True,
        tolerance=config.payload_tolerance,
        radius=config.payload_radius,
    )
    governor = SpeedGovernor(model, robot) if config.speed_governor else None
    return MPCController(robot, config, model, solver, payload, governor)


def ltv_mpc(robot: RobotModel, config: MPCConfig | None = None) -> MPCController:
    """The parametrized LTV-MPC: condensed QP, disturbance observer, payload estimate,
    speed governor (if configured) and controlled stop."""
    config = config or MPCConfig()
    model = Plant(robot, PlantConfig(saturate=False))
    return _with_estimate(robot, config, model, LTVQPSolver(model, config))


def nmpc(
    robot: RobotModel, config: MPCConfig | None = None, options: NMPCConfig | None = None
) -> MPCController:
    """The multiple-shooting NMPC on the same problem (one free input per stage).

    Converged (IPOPT, ``sqpmethod``, FATROP): its NLP is built for one payload (a known one,
    told through ``set_payload``), so no online estimate — it would change only the model
    around the NLP — and no governor. The real-time iteration linearizes the current model
    every step: it has the LTV-MPC's layers (payload estimate, speed governor)."""
    config = (config or MPCConfig()).model_copy(update={"basis": "identity"})
    model = Plant(robot, PlantConfig(saturate=False))
    options = options or NMPCConfig()
    if options.solver == "rti":
        return _with_estimate(robot, config, model, RTISolver(model, config, options))
    payload = PayloadLayer(
        model, robot, estimate=False, release_on_open=False, tolerance=config.payload_tolerance
    )
    converged: Solver = (
        FatropSolver(model, config, options)
        if options.solver == "fatrop"
        else NMPCSolver(model, config, options)
    )
    return MPCController(robot, config, model, converged, payload, None)


def make_controller(
    robot: RobotModel,
    family: str,
    mpc: MPCConfig,
    nmpc_options: NMPCConfig,
    classical: ClassicalConfig,
    delay_periods: int = 0,
    pose_filter: PoseFilter | None = None,
    sensor_noise: tuple[np.ndarray, StateFilterConfig] | None = None,
) -> Controller:
    """The controller of ``family`` (:data:`CONTROLLERS`) with its options, wrapped in a
    delay compensation when the actuator delay ``delay_periods`` is known to it, fed the
    states a :class:`StateFilter` estimates when ``sensor_noise`` (the measured state's
    noise, nx, and the filter's options) is given, and the base pose ``pose_filter``
    estimates when given (a noisy localization)."""
    controller: Controller
    model: Plant | None = None
    if family == "classical":
        controller = ClassicalController(robot, classical)
    else:
        predictive = nmpc(robot, mpc, nmpc_options) if family == "nmpc" else ltv_mpc(robot, mpc)
        controller, model = predictive, predictive.model
    if delay_periods:
        controller = DelayCompensated(controller, robot, delay_periods, mpc.disturbance_gain)
    if sensor_noise is not None:
        noise_std, options = sensor_noise
        model = model or Plant(robot, PlantConfig())
        controller = Estimated(controller, StateFilter(model, robot.n_arm, noise_std, options))
    if pose_filter is not None:
        controller = Estimated(controller, pose_filter)
    return controller
