from collections.abc import Callable
from pathlib import Path

import pytest

from mmtrack.model.robot import RobotModel, load_robot
from mmtrack.model.trajectory import Reference
from mmtrack.plan.files import read_plan_file
from mmtrack.plan.generator import GeneratorConfig, generate_plan
from mmtrack.plan.retime import RetimeConfig, retime
from mmtrack.plan.validate import build_plan

ROOT = Path(__file__).resolve().parents[1]
TRAJECTORIES = ROOT / "trajectories"


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return load_robot("smb_ur5")


@pytest.fixture(scope="session")
def straight_plan(robot):
    return generate_plan(robot, GeneratorConfig(shape="straight"))


@pytest.fixture(scope="session")
def straight_reference(robot, straight_plan) -> Reference:
    """The generated straight plan, retimed with the defaults (once per session)."""
    return retime(robot, straight_plan).reference


@pytest.fixture(scope="session")
def shipped_reference(robot) -> Callable[..., Reference]:
    """``shipped_reference(name, headroom=0.0)``: a plan of ``trajectories/`` retimed, each
    (name, headroom) once per session."""
    cache: dict[tuple[str, float], Reference] = {}

    def get(name: str, headroom: float = 0.0) -> Reference:
        if (name, headroom) not in cache:
            plan = build_plan(read_plan_file(TRAJECTORIES / name), robot)
            cache[name, headroom] = retime(robot, plan, RetimeConfig(headroom=headroom)).reference
        return cache[name, headroom]

    return get
