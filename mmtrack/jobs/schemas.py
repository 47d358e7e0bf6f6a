"""JSON Schemas of the YAML files users write, generated from the configs themselves.

    python -m mmtrack.jobs.schemas      # rewrites mmtrack/configs/schemas/*.schema.json

Editors complete and check a YAML file against its schema: with the YAML language server
(VS Code's YAML extension, Neovim, Helix, …) put a modeline on the file's first line, e.g.
``# yaml-language-server: $schema=<path>/simulate.schema.json`` (the shipped configs carry
one). A test fails when a committed schema is stale.
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from pydantic import BaseModel

from mmtrack.config import json_schema
from mmtrack.jobs.plan import PlanJobConfig
from mmtrack.jobs.simulate import SimulateConfig
from mmtrack.model.robot import RobotConfig
from mmtrack.plan.generator import GeneratorConfig
from mmtrack.sim.scenario import Scenario
from mmtrack.sweep.cases import SweepConfig

SCHEMAS: dict[str, tuple[type[BaseModel], str]] = {
    "plan": (PlanJobConfig, "mmtrack plan config (configs/plan.yaml, --config)"),
    "simulate": (SimulateConfig, "mmtrack simulate config (configs/controllers/*.yaml)"),
    "scenario": (Scenario, "mmtrack scenario (configs/scenarios/*.yaml, --scenario)"),
    "robot": (RobotConfig, "mmtrack robot (configs/robots/*.yaml, --robot)"),
    "generate": (GeneratorConfig, "mmtrack generate options (--set)"),
    "sweep": (SweepConfig, "mmtrack sweep definition (configs/sweeps/*.yaml)"),
}


def schema_text(name: str) -> str:
    """The JSON Schema of config file kind ``name`` (:data:`SCHEMAS`), as committed."""
    cls, title = SCHEMAS[name]
    return json.dumps(json_schema(cls, title), indent=2, sort_keys=True) + "\n"


def schema_folder() -> Path:
    return Path(str(resources.files("mmtrack.configs") / "schemas"))


if __name__ == "__main__":
    for name in SCHEMAS:
        (schema_folder() / f"{name}.schema.json").write_text(schema_text(name))
        print(f"wrote {schema_folder() / f'{name}.schema.json'}")
