"""Scenarios: what the plan did not know (``configs/scenarios/*.yaml``, ``--scenario``).

Obstacles that appear at a time, a part that is not where planned, a payload,
wheel slip, sensor noise, actuator delay and model mismatch. Several files
merge: obstacles add up, the other sections of a later file replace earlier
ones. Every random draw comes from one generator seeded by ``--seed``.
Units: SI (m, s, rad, kg).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Self

import numpy as np
from pydantic import Field, model_validator

from mmtrack.config import ConfigModel, NonNegative, Positive, from_dict, load_yaml, to_dict
from mmtrack.errors import ConfigError
from mmtrack.model.collision import Obstacle
from mmtrack.model.trajectory import Reference
from mmtrack.sim.placement import place


class PartOffset(ConfigModel):
    """The true part pose differs from the planned one.

    ``offset`` [m] and ``yaw`` [rad] are fixed; ``position_std`` and ``yaw_std`` add a
    random draw. The robot perceives the true pose ``perceived_before`` [s] before the
    grasp window starts, with ``perception_noise_std`` [m] of noise on the position.
    """

    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    position_std: NonNegative = 0.0
    yaw_std: NonNegative = 0.0
    perceived_before: NonNegative = 1.0
    perception_noise_std: NonNegative = 0.0


class Payload(ConfigModel):
    """The part's mass [kg] (a solid sphere of ``radius`` [m] at the flange), attached when
    the grasp window ends (until then the station carries the part the flange holds in
    place) and released when the place window ends; ``known_to_controller`` decides
    whether the controller's model carries it too."""

    mass: NonNegative = 0.0
    radius: Positive = 0.05
    known_to_controller: bool = False


class Slip(ConfigModel):
    """Skid-steer slip: the ground speed is ``(1 − longitudinal) v`` and a sideways
    velocity ``lateral_gain · v · ω`` [m/s] appears in turns. The controller's model
    stays the ideal unicycle."""

    longitudinal: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0  # 1: the base does not move
    lateral_gain: float = 0.0


class Noise(ConfigModel):
    """Gaussian noise (standard deviations) on the measured state."""

    position: NonNegative = 0.0  # m, base x and y
    heading: NonNegative = 0.0  # rad
    twist: NonNegative = 0.0  # m/s and rad/s
    joint: NonNegative = 0.0  # rad
    joint_velocity: NonNegative = 0.0  # rad/s

    def std(self, n_arm: int) -> np.ndarray:
        """The standard deviation of every entry of the measured state (nx,)."""
        n = n_arm
        base = [self.position] * 2 + [self.heading] + [self.twist] * 2
        return np.array(base + [self.joint] * n + [self.joint_velocity] * n)


class Distribution(ConfigModel):
    """One random scenario parameter, drawn per seed: exactly one of ``uniform: [low,
    high]``, ``normal: [mean, std]``, ``choice: [values…]`` (equally likely) or
    ``bernoulli: p`` (true with probability ``p``)."""

    uniform: tuple[float, float] | None = None
    normal: tuple[float, NonNegative] | None = None
    choice: tuple[Any, ...] | None = None
    bernoulli: Annotated[float, Field(ge=0.0, le=1.0)] | None = None

    @model_validator(mode="after")
    def _check(self) -> Self:
        given = [
            k for k in ("uniform", "normal", "choice", "bernoulli") if getattr(self, k) is not None
        ]
        if len(given) != 1:
            raise ValueError("give exactly one of uniform, normal, choice, bernoulli")
        if self.uniform is not None and self.uniform[0] > self.uniform[1]:
            raise ValueError("uniform: [low, high] with low <= high")
        if self.choice is not None and not self.choice:
            raise ValueError("choice: give at least one value")
        return self

    def draw(self, rng: np.random.Generator) -> Any:
        if self.uniform is not None:
            return float(rng.uniform(*self.uniform))
        if self.normal is not None:
            return float(rng.normal(*self.normal))
        if self.choice is not None:
            return self.choice[int(rng.integers(len(self.choice)))]
        assert self.bernoulli is not None
        return bool(rng.random() < self.bernoulli)


class Scenario(ConfigModel):
    """Everything a scenario can add to a nominal run."""

    name: str = "nominal"
    obstacles: tuple[Obstacle, ...] = ()
    part: PartOffset | None = None
    payload: Payload | None = None
    slip: Slip = Field(default_factory=Slip)
    noise: Noise = Field(default_factory=Noise)
    delay_periods: int = 0
    delay_known_to_controller: bool = True  # compensated (control/delay.py) when known
    link_mass_scale: float = 1.0
    link_inertia_scale: float = 1.0
    plans: tuple[str, ...] = ()  # plans the scenario's world positions are laid out for
    vary: dict[str, Distribution] = Field(default_factory=dict)  # dotted key → its draw

    def sampled(self, seed: int) -> Scenario:
        """The scenario with every ``vary`` entry drawn for ``seed`` and the obstacles drawn
        absent (``present: false``) removed. The draws come from their own stream of the
        seed (``SeedSequence(seed).spawn``), so varying a parameter does not move the noise
        or the perception draws of the run."""
        if not self.vary:
            return self
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
        data = to_dict(self)
        data["vary"] = {}
        for key in sorted(self.vary):  # sorted: the same draws whatever the file's order
            _assign(data, key, self.vary[key].draw(rng))
        data["obstacles"] = [o for o in data["obstacles"] if o.get("present", True)]
        return from_dict(Scenario, data, f"scenario {self.name!r} (drawn for seed {seed})")

    def placed(self, reference: Reference, reach: float = 0.0) -> Scenario:
        """The scenario with every anchored obstacle placed on ``reference`` (world
        position, heading and appearance time; the anchor dropped); ``reach`` [m] is the
        robot's footprint reach (:func:`mmtrack.model.collision.footprint_reach`) for
        anchors that warn before contact."""
        if not any(o.anchor is not None for o in self.obstacles):
            return self
        obstacles = tuple(place(o, reference, reach) for o in self.obstacles)
        return self.model_copy(update={"obstacles": obstacles})

    def drawn(self, seed: int, reference: Reference, reach: float = 0.0) -> Scenario:
        """The scenario of one run: drawn for ``seed`` (:meth:`sampled`), its anchored
        obstacles placed on ``reference`` (:meth:`placed`)."""
        return self.sampled(seed).placed(reference, reach)

    @property
    def is_drawn(self) -> bool:
        """Nothing left to draw or place (what a run takes)."""
        return not self.vary and all(o.anchor is None for o in self.obstacles)

    @model_validator(mode="after")
    def _check(self) -> Self:
        if not 0 <= self.delay_periods <= 1000:
            raise ValueError("delay_periods must be in 0..1000")
        if self.link_mass_scale <= 0 or self.link_inertia_scale <= 0:
            raise ValueError("link mass and inertia scales must be positive")
        return self


def _assign(data: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` (list entries by index: ``part.offset.0``) of ``data``."""
    node: Any = data
    parts = key.split(".")
    for i, part in enumerate(parts):
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ConfigError(f"vary.{key}: {where} is not an entry of a list of {len(node)}")
            index: Any = int(part)
        elif isinstance(node, dict) and part in node:
            index = part
        else:
            raise ConfigError(f"vary.{key}: the scenario has no {where} (set its section first)")
        if i == len(parts) - 1:
            node[index] = value
        else:
            node = node[index]
            if node is None:
                raise ConfigError(
                    f"vary.{key}: the scenario has no {where} (set its section first)"
                )


def load_scenarios(paths: list[Path]) -> Scenario:
    """Merge scenario files in order (obstacles concatenate, other sections replace)."""
    merged: dict[str, Any] = {}
    names: list[str] = []
    obstacles: list[Any] = []
    for path in paths:
        data = load_yaml(path) or {}
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: a scenario file is a mapping")
        data = dict(data)
        names.append(str(data.pop("name", Path(path).stem)))
        obstacles += list(data.pop("obstacles", []) or [])
        plans = data.pop("plans", None)
        if plans is not None:
            merged["plans"] = sorted(set(merged.get("plans") or plans) & set(plans))
        vary = {**merged.get("vary", {}), **(data.pop("vary", None) or {})}
        merged.update(data)
        merged["vary"] = vary
    merged["name"] = "+".join(names) if names else "nominal"
    merged["obstacles"] = obstacles
    scenario = from_dict(Scenario, merged)
    scenario.sampled(0)  # every varied key names a parameter the scenario has
    return scenario
