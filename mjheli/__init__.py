"""mjheli: the Yamaha R-50 model helicopter of the 2005 Aalborg report, in MuJoCo and in Python."""

from .params import R50, ParameterError, Params, load_params
from .plant import MujocoPlant
from .reference import ReferenceModel
from .trim import TrimResult, trim

__all__ = ["R50", "MujocoPlant", "ParameterError", "Params", "ReferenceModel", "TrimResult", "load_params", "trim"]
