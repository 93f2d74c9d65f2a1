"""mjheli: the Yamaha R-50 model helicopter of the 2005 Aalborg report, in MuJoCo and in Python."""

from importlib.metadata import version as _version

from .errors import MjheliError, ParameterError
from .params import R50, Params, load_params
from .plant import MujocoPlant
from .plants import PLANTS, Plant, make_plant
from .reference import ReferenceModel
from .trim import TrimResult, trim

__version__ = _version("mjheli")
__all__ = [
    "PLANTS", "R50", "MjheliError", "MujocoPlant", "ParameterError", "Params", "Plant", "ReferenceModel",
    "TrimResult", "__version__", "load_params", "make_plant", "trim",
]
