"""What any controller of the helicopter implements, and what it is shown.

A controller is an object with

    sample_time: float                                   # s, a whole number of plant steps
    reset() -> None                                      # before each flight
    update(t: float, observation: np.ndarray) -> array   # the four inputs, absolute

called every `sample_time` with the flight's time t [s] and the observation of OBSERVATION_NAMES
(SI: NED position, body velocity, Euler angles, body rates): the true state with ideal sensors,
the navigation filter's estimate otherwise. The flight loop holds the returned (u_lat, u_long,
u_col, u_ped) until the next sample, clipped to the parameter file's limits (Table 9.1); what was
asked and what was flown are both recorded. The built-in designs (`mjheli.control.controller.
HoverController`) are controllers too, and fly compiled where they can; any other controller flies
through one Python loop (`mjheli.flights.flight.fly`) on either plant.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np

from mjheli.errors import ControllerError, InputError
from mjheli.physics.state import INPUT_NAMES, MEASUREMENT_NAMES, STATE_NAMES

OBSERVATION_NAMES = STATE_NAMES[:12]  # x y z [m, NED], u v w [m/s, body], phi theta psi [rad], p q r [rad/s, body]
OBSERVED_MEASUREMENT = np.array([OBSERVATION_NAMES.index(name) for name in MEASUREMENT_NAMES])  # the seven of chapter 9


@runtime_checkable
class Controller(Protocol):
    sample_time: float

    def reset(self) -> None: ...

    def update(self, t: float, observation: np.ndarray) -> np.ndarray: ...


def controller_name(controller) -> str:
    """What recordings, tables and errors call `controller`: its `name` if it has one, else its class's."""
    name = getattr(controller, "name", None)
    return name if isinstance(name, str) and name else type(controller).__qualname__


def checked_controller(controller, timestep: float) -> Controller:
    """`controller` once it is a Controller whose sample time is a positive whole number of plant
    steps of `timestep` [s], or an InputError that says what it lacks."""
    name = controller_name(controller)
    if not isinstance(controller, Controller):
        missing = [part for part in ("sample_time", "reset", "update") if not hasattr(controller, part)]
        raise InputError(f"controller {name} lacks {', '.join(missing)}: a controller has sample_time [s], reset() and "
                         "update(t, observation) (mjheli.control.interface)")
    sample_time = controller.sample_time
    steps = sample_time / timestep if isinstance(sample_time, (int, float)) and not isinstance(sample_time, bool) else math.nan
    if not (steps >= 1.0 - 1e-9 and abs(steps - round(steps)) <= 1e-9):
        raise InputError(f"controller {name} has sample_time {sample_time!r}: it must be a positive whole number of "
                         f"the plant's {timestep:g} s steps")
    return controller


def command_of(controller, t: float, observation: np.ndarray) -> np.ndarray:
    """The controller's answer at t as four finite numbers, or a ControllerError naming the controller
    and the time: it raised, or gave the wrong shape or a non-finite value."""
    name = controller_name(controller)
    try:
        answer = controller.update(t, observation)
    except Exception as error:  # the boundary to code of the user's: whatever it raises ends the flight, named
        raise ControllerError(f"controller {name} raised {type(error).__name__} at t = {t:.2f} s: {error}", time=t,
                              controller=name) from error
    try:
        command = np.array(answer, dtype=float)
    except (TypeError, ValueError) as error:
        raise ControllerError(f"controller {name} returned {answer!r} at t = {t:.2f} s, not numbers ({error})", time=t,
                              controller=name) from None
    if command.shape != (len(INPUT_NAMES),):
        raise ControllerError(f"controller {name} returned shape {command.shape} at t = {t:.2f} s: it must return the "
                              f"{len(INPUT_NAMES)} inputs {', '.join(INPUT_NAMES)}", time=t, controller=name)
    if not np.all(np.isfinite(command)):
        bad = ", ".join(f"{INPUT_NAMES[i]} = {command[i]}" for i in np.flatnonzero(~np.isfinite(command)))
        raise ControllerError(f"controller {name} returned a non-finite input at t = {t:.2f} s: {bad}", time=t, controller=name)
    return command
