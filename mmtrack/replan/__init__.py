"""Replanning: the base path deformed around what appears in the way.

The stage between what the robot perceives (the scenario runtime's obstacle events) and
the tracking controller. A tracker linearized about its reference cannot invent a detour
for a non-holonomic base, so the deviation goes into the reference: when a static
obstacle the robot knows of comes within the swept spheres + margin of the remaining
reference inside a look-ahead, the rest of the base path is offset to one side
(:mod:`.detour`, the side chosen once, :mod:`.conflict`), the arm re-solved so the tool
keeps its task in the grasp and place windows, the motion retimed from the current moving
state by a smooth slowdown checked against every limit at the check rate
(:mod:`.warp`, :mod:`.splice`), and the new reference handed to the controller
(:mod:`.replanner`).
"""

from mmtrack.replan.config import ReplanConfig
from mmtrack.replan.replanner import Replanner

__all__ = ["ReplanConfig", "Replanner"]
