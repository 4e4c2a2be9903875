"""doorway: plan approach, opening and traversal of push and pull doors for mobile manipulators.

The planner follows Sinaei et al., "Motion Planning for Mobile Manipulators Navigating Doorways via
Model Predictive Control": one nonlinear program over the coupled robot-door state
``[x, y, theta_base, theta_door]`` solved with IPOPT through CasADi.
"""

from .exceptions import DoorwayError, PlanFileError, PlanningError, SceneError
from .plan import Plan, load_plan, save_plan
from .planning.planner import plan
from .scene import Scene, load_scene, parse_scene
from .verify import VerificationReport, verify

__all__ = [
    "DoorwayError",
    "Plan",
    "PlanFileError",
    "PlanningError",
    "Scene",
    "SceneError",
    "VerificationReport",
    "load_plan",
    "load_scene",
    "parse_scene",
    "plan",
    "save_plan",
    "verify",
]

__version__ = "0.1.0"
