"""Controllers by name: the registered families beside the LQ designs, and one of the user's own
from an importable module or a Python file.

A spec is NAME (a key of CONTROLLERS), MODULE:NAME or FILE.py:NAME, where NAME is a class or a
factory called with the helicopter's `Params`; what it makes must be a
`mjheli.control.interface.Controller`. A registered name stands for a factory, or for the spec of
one in a layer above this one (the trained policy of `mjheli.envs`). On Dask workers, a controller
from MODULE:NAME is imported by name, so the module must be on their path; one from a file travels
by value (Dask's cloudpickle: the file is not a module there), and what the file imports must be
installed on the workers.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from pathlib import Path

from mjheli.control.interface import Controller, controller_name
from mjheli.control.pid import pid_controller
from mjheli.errors import InputError
from mjheli.physics.params import Params

CONTROLLERS: dict[str, Callable[[Params], Controller] | str] = {
    "pid": pid_controller,  # the cascaded PID (mjheli.control.pid)
    "ppo": "mjheli.envs.policy:hover_ppo",  # the PPO policy of scripts/train_ppo.py (needs gymnasium: the test or rl extra)
}


def make_controller(spec: str, params: Params) -> Controller:
    """The controller `spec` names, made for `params`; an InputError of one line says what is wrong."""
    if spec in CONTROLLERS:
        registered = CONTROLLERS[spec]
        return make_controller(registered, params) if isinstance(registered, str) else registered(params)
    where, colon, name = spec.rpartition(":")
    if not colon or not where or not name.isidentifier():
        known = f"{', '.join(CONTROLLERS)}, " if CONTROLLERS else ""
        raise InputError(f"controller {spec!r}: expected a registered name ({known}or MODULE:NAME, FILE.py:NAME with NAME "
                         "a class or a factory taking the Params)")
    module = _load(spec, where)
    factory = getattr(module, name, None)
    if not callable(factory):
        raise InputError(f"controller {spec!r}: {where} has no class or factory {name!r}")
    try:
        controller = factory(params)
    except Exception as error:  # the user's code: whatever it raises is reported, in one line
        raise InputError(f"controller {spec!r}: {name}(params) raised {type(error).__name__}: {error}") from None
    if not isinstance(controller, Controller):
        raise InputError(f"controller {spec!r}: {name}(params) made {controller_name(controller)}, which lacks sample_time, "
                         "reset() or update(t, observation) (mjheli.control.interface)")
    return controller


def _load(spec: str, where: str):
    """The module of a spec: a file ending in .py, or an importable module."""
    try:
        if where.endswith(".py"):
            path = Path(where)
            if not path.is_file():
                raise InputError(f"controller {spec!r}: no file {where}")
            loader = importlib.util.spec_from_file_location(path.stem, path)
            module = importlib.util.module_from_spec(loader)
            loader.loader.exec_module(module)
            return module
        return importlib.import_module(where)
    except InputError:
        raise
    except Exception as error:  # a missing module, or one that fails as it loads
        raise InputError(f"controller {spec!r}: {where} cannot be loaded: {type(error).__name__}: {error}") from None
