"""The errors mjheli raises: one base class, and the few kinds a caller needs to tell apart.

Catch `MjheliError` for "this flight, file or input could not be used"; the subclasses say why.
Each also derives from the built-in exception it refines, so ``except ValueError`` keeps working.
`ConditionsWarning` is the one warning about what a flight is asked to meet.
"""

from __future__ import annotations


class MjheliError(Exception):
    """Base class of every error mjheli raises on purpose."""


class ParameterError(MjheliError, ValueError):
    """A parameter set or file that cannot describe a helicopter; the message names the field."""


class InputError(MjheliError, ValueError):
    """A state, input vector or argument that mjheli cannot use; the message names the entry."""


class NonFiniteError(InputError):
    """A state, input or result holding NaN or infinity."""


class DivergenceError(NonFiniteError):
    """A plant's solution left the finite numbers, or its integrator flagged it as diverging.

    The message leads with one sentence: which plant, when, the worst state entry and what
    usually causes it; its second line has the full dump. `time` [s], `state` ({name: value} of
    the last state, which may hold NaN) and `detail` (the dump) are attributes.
    """

    def __init__(self, message: str, *, time: float | None = None, state: dict | None = None, detail: str = ""):
        super().__init__(message + (f"\n{detail}" if detail else ""))
        self.time = time
        self.state = state or {}
        self.detail = detail


class EulerSingularityError(MjheliError, ValueError):
    """The 3-2-1 Euler kinematics are singular: cos(theta) = 0."""


class GroundError(MjheliError):
    """A flight in real conditions (mjheli.flights.mission) came down to the ground it starts above
    outside a take-off or a landing, or tipped over onto its fuselage, or the reference model's
    skids reached the ground it was given (`set_ground`; it models no contact).

    `time` [s] is the sample at which it was at or below the ground and `speed` its descent speed
    then [m/s, NED z velocity, positive down]: the impact speed.
    """

    def __init__(self, message: str, *, time: float, speed: float):
        super().__init__(message)
        self.time = time
        self.speed = speed


class RotorConvergenceError(MjheliError, ArithmeticError):
    """The thrust / inflow / flapping solution did not converge."""


class TrimError(MjheliError, ArithmeticError):
    """No hover trim was found for a parameter set."""


class ReplayDivergedError(MjheliError):
    """An open-loop replay drifted away from the trajectory it replays, or its plant failed.

    `states` holds the replay up to the last sample that still followed the flight (M rows at
    the flight's first M sample times) and `time` the sample time at which it stopped [s].
    """

    def __init__(self, message: str, *, states=None, time: float | None = None):
        super().__init__(message)
        self.states = states
        self.time = time


class ControllerError(MjheliError):
    """A controller raised, or answered with something other than four finite inputs: the flight
    ends there. `time` is the sample's [s]; `controller` the controller's name."""

    def __init__(self, message: str, *, time: float, controller: str):
        super().__init__(message)
        self.time = time
        self.controller = controller


class RecordingError(MjheliError, OSError):
    """A recording that cannot be written where asked; the message names the path and the reason."""


class ResultsError(MjheliError, OSError):
    """A campaign's results file, or its partial results, that cannot be written, read or resumed;
    the message names the path and what to do."""


class ViewerError(MjheliError, OSError):
    """No viewer could be reached, found or started; the message says which and why."""


class ConditionsWarning(UserWarning):
    """Flight conditions that are flown as given but contradict themselves: turbulence of a named
    severity that does not match the steady wind, or turbulence from the wind in calm air (which is
    none); the message says which numbers and what to give instead."""
