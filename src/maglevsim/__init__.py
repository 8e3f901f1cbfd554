"""maglevsim: suspension dynamics of EMS maglev vehicles over real guideways.

The model is the 3-DOF state-space model of Park, Noh, Kang, Han, Kim and Park, "Modeling and
Validation of 3DOF Dynamics of Maglev Vehicle Considering Guideway", as pinned down in docs/model.md.
"""

from . import geometry, simulation
from .errors import (CampaignError, InputError, MaglevError, ParameterError, RangeWarning, RecordError, ScenarioError,
                     StabilityError)
from .inputs import joint_inputs, jump
from .loop import OUTPUTS, closed_loop, plant
from .parameters import Parameters
from .guideway import Guideway
from .scenario import Scenario, run_scenario
from .simulation import Result, discretize, simulate
from .system import LinearSystem, connect

__all__ = [
    "Parameters", "LinearSystem", "Result", "closed_loop", "plant", "connect", "jump", "joint_inputs", "simulate",
    "discretize", "Guideway", "Scenario", "run_scenario", "simulation", "geometry",
    "OUTPUTS", "MaglevError", "ParameterError", "StabilityError", "InputError", "ScenarioError", "RecordError",
    "CampaignError", "RangeWarning",
]
__version__ = "0.1.0"
