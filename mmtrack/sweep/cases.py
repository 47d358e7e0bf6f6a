"""A sweep's cases: the grid of plans × scenarios × controllers × settings × seeds.

A case is a pure function of what it names (plan file content, robot, controller,
scenario, ``--set`` overrides, seed): :func:`case_id` hashes exactly that, so a rerun of
the same sweep recognizes the cases its results already hold (resume), on any machine.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field, model_validator

from mmtrack import __version__
from mmtrack.config import ConfigModel
from mmtrack.errors import ConfigError
from mmtrack.io.text import read_bytes

NOMINAL = "nominal"  # the scenario name of "no scenario"
MAX_CASES = 1_000_000


class Grid(ConfigModel):
    """One more grid of a sweep: its keys replace the definition's (``grids:``)."""

    plans: Annotated[tuple[str, ...], Field(min_length=1)] | None = None
    scenarios: Annotated[tuple[str, ...], Field(min_length=1)] | None = None
    controllers: Annotated[tuple[str, ...], Field(min_length=1)] | None = None
    settings: dict[str, tuple[Any, ...]] | None = None
    seeds: tuple[int, int] | None = None


class SweepConfig(ConfigModel):
    """A sweep definition (``mmtrack sweep SWEEP.yaml``).

    Attributes
    ----------
    plans : plan files (CSV/YAML/JSON), relative to the sweep file's folder
    scenarios : shipped scenario names or YAML files; ``nominal`` for none; ``a+b`` merges
    controllers : shipped controller names or YAML files
    settings : ``key.path`` → the values to sweep (every combination is a setting)
    seeds : ``[start, stop)`` of the seeds of every group
    robot : the robot (a shipped name or a robot YAML)
    grids : when given, the cases are the union of these grids, each the definition with
        the keys the grid gives replaced (e.g. the slow NMPCs on the nominal case only)
    """

    plans: Annotated[tuple[str, ...], Field(min_length=1)]
    scenarios: Annotated[tuple[str, ...], Field(min_length=1)] = (NOMINAL,)
    controllers: Annotated[tuple[str, ...], Field(min_length=1)] = ("ltv_mpc",)
    settings: dict[str, tuple[Any, ...]] = Field(default_factory=dict)
    seeds: tuple[int, int] = (0, 10)
    robot: str = "smb_ur5"
    grids: tuple[Grid, ...] = ()

    @model_validator(mode="after")
    def _check(self) -> SweepConfig:
        for grid in self.subgrids():
            start, stop = grid.seeds
            if not 0 <= start < stop < 2**63:
                raise ValueError("seeds must be [start, stop) with 0 <= start < stop < 2^63")
            for key, values in grid.settings.items():
                if not values:
                    raise ValueError(f"settings.{key}: give at least one value")
        return self

    def subgrids(self) -> list[SweepConfig]:
        """The grids whose union is the sweep (itself when it has no ``grids``)."""
        if not self.grids:
            return [self]
        base = self.model_dump(exclude={"grids"})
        return [
            self.model_construct(**{**base, **grid.model_dump(exclude_none=True)})
            for grid in self.grids
        ]


@dataclass(frozen=True)
class Case:
    """One closed-loop run of a sweep."""

    plan: str
    plan_sha256: str
    scenario: str
    controller: str
    setting: tuple[str, ...]  # "key=value" overrides
    seed: int
    robot: str

    @property
    def case_id(self) -> str:
        """Hash of everything the run depends on (and mmtrack's version)."""
        identity = {**asdict(self), "plan": Path(self.plan).name, "version": __version__}
        text = json.dumps(identity, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    @property
    def group(self) -> tuple[str, str, str, str]:
        """What the report aggregates seeds over: plan × scenario × controller × setting."""
        return (Path(self.plan).name, self.scenario, self.controller, " ".join(self.setting))


def _settings(settings: dict[str, tuple[Any, ...]]) -> list[tuple[str, ...]]:
    keys = sorted(settings)
    combos = itertools.product(*(settings[k] for k in keys))
    return [tuple(f"{k}={_text(v)}" for k, v in zip(keys, combo)) for combo in combos]


def _text(value: Any) -> str:
    return json.dumps(value) if not isinstance(value, str) else value


def expand(config: SweepConfig, base: Path) -> list[Case]:
    """Every case of ``config`` (each once, grids in order); plan paths relative to
    ``base`` (the sweep file's folder)."""
    cases: dict[str, Case] = {}
    for grid in config.subgrids():
        for case in _expand_grid(grid, base):
            cases.setdefault(case.case_id, case)
        if len(cases) > MAX_CASES:
            raise ConfigError(f"the sweep has more than {MAX_CASES} cases")
    return list(cases.values())


def _expand_grid(config: SweepConfig, base: Path) -> list[Case]:
    plans = []
    for name in config.plans:
        path = (Path(name) if Path(name).is_absolute() else base / name).absolute()
        digest = hashlib.sha256(read_bytes(path, "plan")).hexdigest()
        plans.append((str(path), digest))
    settings = _settings(config.settings)
    start, stop = config.seeds
    count = len(plans) * len(config.scenarios) * len(config.controllers) * len(settings)
    if count * (stop - start) > MAX_CASES:
        raise ConfigError(f"the sweep has {count * (stop - start)} cases (at most {MAX_CASES})")
    grid = itertools.product(plans, config.scenarios, config.controllers, settings)
    return [
        Case(path, digest, scenario, controller, setting, seed, config.robot)
        for (path, digest), scenario, controller, setting in grid
        for seed in range(start, stop)
    ]
