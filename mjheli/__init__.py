"""mjheli: the Yamaha R-50 model helicopter of the 2005 Aalborg report, in MuJoCo and in Python.

The package is layered, each subpackage importing only from those before it and from
`mjheli.errors`: physics, plants, conditions, control, flights, recording, campaigns; the
`mjheli` command (`mjheli.cli`) sits on top. The names below are the ones most programs need.
"""

from importlib.metadata import version as _version

from mjheli.control.controller import HoverController
from mjheli.control.interface import OBSERVATION_NAMES, Controller
from mjheli.control.trim import TrimResult, trim
from mjheli.errors import MjheliError, ParameterError
from mjheli.flights.flight import fly, initial_state, time_to_hover
from mjheli.flights.scenarios import SCENARIOS
from mjheli.physics.params import R50, Params, load_params
from mjheli.plants.mujoco import MujocoPlant
from mjheli.plants.reference import ReferenceModel
from mjheli.plants.registry import PLANTS, Plant, make_plant

__version__ = _version("mjheli")
__all__ = [
    "OBSERVATION_NAMES", "PLANTS", "R50", "SCENARIOS", "Controller", "HoverController", "MjheliError", "MujocoPlant",
    "ParameterError", "Params", "Plant",
    "ReferenceModel", "TrimResult", "__version__", "fly", "initial_state", "load_params", "make_plant", "time_to_hover", "trim",
]
