from pathlib import Path

import pytest

from mmtrack.model.robot import RobotModel, load_robot
from mmtrack.plan.generator import GeneratorConfig, generate_plan

ROOT = Path(__file__).resolve().parents[1]
TRAJECTORIES = ROOT / "trajectories"


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return load_robot("smb_ur5")


@pytest.fixture(scope="session")
def straight_plan(robot):
    return generate_plan(robot, GeneratorConfig(shape="straight"))
