"""The interface every plant satisfies, and the one registry that names the plants.

A plant is a simulation of the helicopter that `mjheli.flights.flight.fly` can fly: it holds the
state (`mjheli.physics.state.STATE_NAMES`), takes the four pilot inputs and advances in fixed physics
steps. To add one, write a class with these members and a class attribute `name`, and add it
to `PLANTS`; the CLI's choices, `make_plant`, trajectories and recordings take their names
from here.
"""

from __future__ import annotations

from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from mjheli.errors import InputError
from mjheli.physics.params import R50, Params
from mjheli.plants.mujoco import MujocoPlant
from mjheli.plants.reference import ReferenceModel


@runtime_checkable
class Plant(Protocol):
    """What `fly`, `replay` and the recording use of a plant."""

    name: ClassVar[str]  # registry key, also the label of its trajectories and recordings
    models_contact: ClassVar[bool]  # whether it flies on the ground (the skids' contact, `contacts()`) or stops there
    params: Params
    timestep: float  # s, one physics step

    @property
    def time(self) -> float: ...  # s since the last reset

    @property
    def state(self) -> np.ndarray: ...  # (N_STATES,) a copy

    def reset(self, state) -> None: ...  # start from a state vector at time 0, in still air

    def set_wind(self, wind) -> None: ...  # the air's motion for the next steps (mjheli.physics.state.WIND_NAMES)

    # the ground's NED height [m, positive down] or None (free air, the default), held across resets:
    # the MuJoCo plant lands on it, the reference model stops there with GroundError (mjheli.plants.ground)
    def set_ground(self, z) -> None: ...

    def step(self, inputs, n: int = 1) -> np.ndarray: ...  # n steps with inputs held; the new state


PLANTS: dict[str, type[Plant]] = {plant.name: plant for plant in (MujocoPlant, ReferenceModel)}


def make_plant(name: str, params: Params = R50, timestep: float = 0.001) -> Plant:
    """A new plant of the registered kind `name` ("mujoco" or "reference")."""
    try:
        kind = PLANTS[name]
    except KeyError:
        raise InputError(f"plant must be one of {', '.join(map(repr, PLANTS))}, got {name!r}") from None
    return kind(params, timestep)
