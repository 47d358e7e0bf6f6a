"""The mobile manipulator model: a planar base joint carrying an arm from a URDF.

The pinocchio model has a ``JointModelPlanar`` root (configuration
``x, y, cos θ, sin θ``; velocity ``(v_x, v_y, ω)`` in the base frame), the base
body's inertia on it, and the arm URDF appended at the mount pose. A unicycle
base has body velocity ``(v, 0, ω)`` and joint acceleration ``(v̇, 0, ω̇)``; the
non-holonomic constraint ``v_y = 0`` is imposed by the callers, not by the model.

Throughout, ``base`` is the pose ``(x, y, θ)`` [m, m, rad], ``q`` the arm
joint positions [rad], ``base_velocity`` the body twist ``(v_x, v_y, ω)``
[m/s, m/s, rad/s] and ``qd``/``qdd`` the arm joint velocities/accelerations.
"""

from __future__ import annotations

import copy
from importlib import resources
from pathlib import Path
from typing import Any, Self, overload

import numpy as np
import pinocchio as pin
from pydantic import Field, model_validator

from mmtrack.config import ConfigModel, Positive, from_dict, load_yaml
from mmtrack.errors import ConfigError, InputError
from mmtrack.io.text import decode_text, read_bytes
from mmtrack.model.arm_chain import arm_kinematics
from mmtrack.model.urdf import whole_body_model

SHIPPED_ROBOTS = ("smb_ur5",)
DEFAULT_ROBOT = "smb_ur5"


class MountPose(ConfigModel):
    """Arm base pose in the base frame: translation [m] and roll-pitch-yaw [rad]."""

    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


class BaseParams(ConfigModel):
    """Mobile base: rigid box on a unicycle (skid-steer) drive."""

    mass: Positive = 109.0
    size: tuple[Positive, Positive, Positive] = (0.84, 0.84, 0.41)
    com: tuple[float, float, float] = (0.0, 0.0, 0.205)
    wheel_radius: Positive = 0.2032
    track_width: Positive = 0.72
    mount: MountPose = Field(default_factory=MountPose)


class Limits(ConfigModel):
    """Actuator and safety limits. Arm arrays are in chain order; every hardware limit is
    required (a robot file without one must not inherit another robot's); the jerk limits
    are optional planning limits (without them jerk is not reported)."""

    joint_velocity: tuple[float, ...]
    joint_acceleration: tuple[float, ...]
    joint_torque: tuple[float, ...]
    joint_jerk: tuple[float, ...] | None = None  # planning limits: None, not reported
    joint_position_lower: tuple[float, ...] | None = None
    joint_position_upper: tuple[float, ...] | None = None
    tool_speed: Positive
    base_v: Positive
    base_omega: Positive
    base_v_dot: Positive
    base_omega_dot: Positive
    wheel_speed: Positive
    base_v_ddot: Positive | None = None
    base_omega_ddot: Positive | None = None

    def scaled(self, fraction: float, names: tuple[str, ...] | None = None) -> Limits:
        """Every rate limit (joint speeds, accelerations, torques, base twist and its rates,
        wheel and tool speed), or only those ``names``, at ``fraction`` of its value; joint
        position limits unchanged."""
        scaled: dict[str, Any] = {}
        for name in type(self).model_fields:
            value = getattr(self, name)
            chosen = names is None or name in names
            if value is not None and not name.startswith("joint_position") and chosen:
                scaled[name] = (
                    tuple(fraction * v for v in value)
                    if isinstance(value, tuple)
                    else fraction * value
                )
        return self.model_copy(update=scaled)

    def check_arm(self, joints: tuple[str, ...]) -> None:
        """Each per-joint limit given has one value per arm joint (``joints``), the rate
        limits are positive and the position limits ordered; a ValueError says which not."""
        n, jerk = len(joints), self.joint_jerk
        if jerk is not None and (len(jerk) != n or min(jerk) <= 0):
            raise ValueError(f"limits.joint_jerk: expected {n} positive values, got {list(jerk)}")
        for name in ARM_LIMITS:
            values = getattr(self, name)
            if values is None:
                continue
            if len(values) != n:
                raise ValueError(
                    f"limits.{name}: expected {n} values (arm joints {', '.join(joints)}), "
                    f"got {len(values)}"
                )
            if not name.startswith("joint_position") and min(values) <= 0:
                raise ValueError(f"limits.{name}: values must be positive")
        lower, upper = self.joint_position_lower, self.joint_position_upper
        if lower is not None and upper is not None and any(a >= b for a, b in zip(lower, upper)):
            raise ValueError("limits: joint_position_lower must be below joint_position_upper")


ARM_LIMITS = (
    "joint_velocity",
    "joint_acceleration",
    "joint_torque",
    "joint_position_lower",
    "joint_position_upper",
)
"""The per-joint limits of :class:`Limits` (one value per arm joint; the jerk is optional)."""


class Poses(ConfigModel):
    """Named arm configurations [rad]."""

    transport: tuple[float, ...] | None = None


class CollisionSphere(ConfigModel):
    """A collision sphere fixed to a frame: offset in the frame [m] and radius [m]."""

    frame: str
    radius: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = ""

    @model_validator(mode="after")
    def _check(self) -> Self:
        if self.radius <= 0:
            raise ValueError("collision sphere radius must be positive")
        return self


class RobotConfig(ConfigModel):
    """Contents of a robot YAML file."""

    name: str
    urdf: str
    ee_frame: str
    limits: Limits
    base: BaseParams = Field(default_factory=BaseParams)
    poses: Poses = Field(default_factory=Poses)
    collision: tuple[CollisionSphere, ...] = ()


def robot_config_path(robot: str | Path | None) -> Path:
    """Resolve ``--robot``: a shipped robot name or a path to a robot YAML file."""
    if robot is None:
        robot = DEFAULT_ROBOT
    if str(robot) in SHIPPED_ROBOTS:
        return Path(str(resources.files("mmtrack.configs") / "robots" / f"{robot}.yaml"))
    path = Path(robot)
    if not path.is_file():
        raise InputError(
            f"robot '{robot}': no such file and not a shipped robot ({', '.join(SHIPPED_ROBOTS)})"
        )
    return path


def load_robot(robot: str | Path | None = None) -> RobotModel:
    """Load a robot YAML (shipped name or path) and build its :class:`RobotModel`."""
    path = robot_config_path(robot)
    raw = load_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: a robot file is a mapping")
    try:
        config = from_dict(RobotConfig, raw, "")
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    urdf = (path.parent / config.urdf).resolve()
    return RobotModel(config, urdf)


class _LimitArray:
    """A per-joint limit of :attr:`RobotModel.limits` as a read-only array, made when the
    limits are set (the MPC step and the loop read them every period)."""

    def __init__(self, field_name: str, doc: str) -> None:
        self.field_name, self.__doc__ = field_name, doc

    @overload
    def __get__(self, robot: None, owner: type) -> _LimitArray: ...

    @overload
    def __get__(self, robot: RobotModel, owner: type | None = None) -> np.ndarray: ...

    def __get__(
        self, robot: RobotModel | None, owner: type | None = None
    ) -> np.ndarray | _LimitArray:
        if robot is None:  # looked up on the class
            return self
        return robot._limit_arrays[self.field_name]


def _resolved(limits: Limits, model: pin.Model) -> Limits:
    """``limits`` with the joint position limits from the URDF where the YAML has none."""
    lower = limits.joint_position_lower or tuple(model.lowerPositionLimit[4:])
    upper = limits.joint_position_upper or tuple(model.upperPositionLimit[4:])
    return limits.model_copy(
        update={
            "joint_position_lower": tuple(float(v) for v in lower),
            "joint_position_upper": tuple(float(v) for v in upper),
        }
    )


def _arrays(limits: Limits) -> dict[str, np.ndarray]:
    """The per-joint limits as read-only arrays."""
    out = {}
    for name, value in limits.model_dump().items():
        if isinstance(value, tuple | list):
            out[name] = np.array(value, dtype=float)
            out[name].setflags(write=False)
    return out


def _check(robot: RobotModel) -> None:
    """The robot file's limits, poses and collision frames against the model."""
    n = robot.n_arm
    try:
        robot.limits.check_arm(robot.joint_names)  # positions resolved from the URDF
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    transport = robot.config.poses.transport
    if transport is not None and len(transport) != n:
        raise ConfigError(f"poses.transport: expected {n} values")
    for k, sphere in enumerate(robot.config.collision):
        if not robot.model.existFrame(sphere.frame):
            raise ConfigError(f"collision[{k}]: no frame named '{sphere.frame}'")


class RobotModel:
    """Whole-body model of the mobile manipulator, with its limits.

    Parameters
    ----------
    config
        The parsed robot YAML.
    urdf
        Path of the arm URDF (a placeholder naming the robot when built from ``urdf_text``).
    urdf_text
        The URDF's text instead of a file (a robot carried in a reference file).
    """

    def __init__(
        self, config: RobotConfig, urdf: Path | None = None, urdf_text: str | None = None
    ) -> None:
        self.config = config
        self.urdf = urdf or Path(f"<{config.name} URDF from the reference file>")
        self._urdf_text = urdf_text
        self.model = whole_body_model(config.base, self.urdf, urdf_text)
        self.data = self.model.createData()
        self.n_arm = self.model.nv - 3
        self.joint_names: tuple[str, ...] = tuple(self.model.names[2:])
        if not self.model.existFrame(config.ee_frame):
            raise InputError(f"{urdf}: no frame named '{config.ee_frame}' (ee_frame)")
        self.ee_frame_id = self.model.getFrameId(config.ee_frame)
        self.arm = arm_kinematics(self.model, self.ee_frame_id)  # batched, mount frame
        self.wheel_radius = config.base.wheel_radius
        self.track_width = config.base.track_width
        self.limits = _resolved(config.limits, self.model)
        _check(self)

    @property
    def limits(self) -> Limits:
        return self._limits

    @limits.setter
    def limits(self, limits: Limits) -> None:
        self._limits, self._limit_arrays = limits, _arrays(limits)

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def urdf_text(self) -> str:
        """The arm URDF's text (read from :attr:`urdf` unless the model was built from text)."""
        if self._urdf_text is not None:
            return self._urdf_text
        return decode_text(read_bytes(self.urdf, "URDF"), str(self.urdf))

    @property
    def u_max(self) -> np.ndarray:
        """Bounds of the input ``(v̇, ω̇, τ)`` [m/s², rad/s², N m] (symmetric)."""
        return np.concatenate(([self.limits.base_v_dot, self.limits.base_omega_dot], self.tau_max))

    def with_limits(self, limits: Limits) -> RobotModel:
        """This robot with other ``limits`` (e.g. :meth:`Limits.scaled`); shares the
        pinocchio model."""
        other = copy.copy(self)
        other.limits = limits
        return other

    # -- the limits as arrays (views of ``limits``, held once) ---------------------
    q_lower = _LimitArray("joint_position_lower", "Joint position lower limits [rad].")
    q_upper = _LimitArray("joint_position_upper", "Joint position upper limits [rad].")
    qd_max = _LimitArray("joint_velocity", "Joint speed limits [rad/s].")
    qdd_max = _LimitArray("joint_acceleration", "Joint acceleration limits [rad/s²].")
    tau_max = _LimitArray("joint_torque", "Joint torque limits [N m].")

    # -- state conversions ------------------------------------------------
    def configuration(self, base: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration ``(x, y, cos θ, sin θ, q)`` of pose ``base`` and arm ``q``."""
        x, y, theta = base
        return np.concatenate(([x, y, np.cos(theta), np.sin(theta)], q))

    # -- kinematics -------------------------------------------------------
    def ee_pose(self, base: np.ndarray, q: np.ndarray) -> pin.SE3:
        """End-effector pose in the world frame."""
        q_full = self.configuration(base, q)
        pin.framesForwardKinematics(self.model, self.data, q_full)
        return pin.SE3(self.data.oMf[self.ee_frame_id])

    def ee_jacobian(self, base: np.ndarray, q: np.ndarray) -> np.ndarray:
        """6 x (3 + n) Jacobian of the end-effector twist (linear; angular), world-aligned.

        Columns: the planar base velocity ``(v_x, v_y, ω)`` in the base frame, then
        the arm joints. Maps generalized velocity to ``(ṗ [m/s], ω [rad/s])``.
        """
        q_full = self.configuration(base, q)
        return pin.computeFrameJacobian(
            self.model, self.data, q_full, self.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
        ).copy()

    # -- dynamics ---------------------------------------------------------
    def inverse_dynamics(
        self,
        base: np.ndarray,
        q: np.ndarray,
        base_velocity: np.ndarray,
        qd: np.ndarray,
        base_acceleration: np.ndarray,
        qdd: np.ndarray,
    ) -> np.ndarray:
        """Whole-body RNEA: generalized forces ``[τ_base (3); τ_arm (n)]`` [N, N, N m; N m].

        With the base motion imposed, the arm rows are the joint torques that
        realise ``qdd`` while the base moves (docs/controllers.md, the plant).
        """
        return pin.rnea(
            self.model,
            self.data,
            self.configuration(base, q),
            np.concatenate((base_velocity, qd)),
            np.concatenate((base_acceleration, qdd)),
        ).copy()

    def mass_matrix(self, base: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Symmetric whole-body joint-space inertia matrix (3 + n square)."""
        M = pin.crba(self.model, self.data, self.configuration(base, q))
        return np.triu(M) + np.triu(M, 1).T

    def wheel_speeds(self, v: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Right and left wheel angular speeds [rad/s] of a unicycle twist (thesis eq. 2.6)."""
        half = self.track_width / 2
        return (v + half * omega) / self.wheel_radius, (v - half * omega) / self.wheel_radius


def split_configuration(q_full: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :meth:`RobotModel.configuration`: ``(base pose, arm q)``."""
    theta = np.arctan2(q_full[3], q_full[2])
    return np.array([q_full[0], q_full[1], theta]), np.array(q_full[4:])
