"""The state and input layouts, named once and checked at every public boundary."""

from __future__ import annotations

import math
import sys

import numpy as np

from mjheli.errors import DivergenceError, InputError, NonFiniteError

STATE_NAMES = (
    "x", "y", "z",  # EF position [m], z down
    "u", "v", "w",  # BF velocity [m/s]
    "phi", "theta", "psi",  # 3-2-1 Euler angles [rad]
    "p", "q", "r",  # BF angular rates [rad/s]
    "beta_CR1s", "beta_CR1c", "beta_CR1s_dot", "beta_CR1c_dot",  # control-rotor flapping [rad, rad/s]
    "beta_1s", "beta_1c",  # main-rotor tip-path plane [rad]: states of first-order flapping, else constant
    "r_fb",  # yaw-rate gyro's filtered rate [rad of tail pitch]: a state with a gyro, else constant
)
N_STATES = len(STATE_NAMES)
INPUT_NAMES = ("u_lat", "u_long", "u_col", "u_ped")  # [rad, rad, rad, N or rad]; ranges: Params.input_limits
MEASUREMENT_NAMES = ("u", "v", "w", "p", "q", "r", "psi")  # what the controller sees (docs/model.md 11)
# The air the helicopter flies in, as the plants take it (`set_wind`): its velocity over the earth,
# NED [m/s], and its angular velocity (turbulence's rotational part), NED [rad/s].
WIND_NAMES = ("wind_n", "wind_e", "wind_d", "wind_p", "wind_q", "wind_r")
WIND_SIZE = len(WIND_NAMES)

(X, Y, Z, U, V, W, PHI, THETA, PSI, P, Q, R,
 BETA_CR1S, BETA_CR1C, BETA_CR1S_DOT, BETA_CR1C_DOT, BETA_1S, BETA_1C, R_FB) = range(N_STATES)
U_LAT, U_LONG, U_COL, U_PED = range(4)

POSITION = slice(X, Z + 1)
VELOCITY = slice(U, W + 1)
EULER = slice(PHI, PSI + 1)
RATES = slice(P, R + 1)
CONTROL_ROTOR = slice(BETA_CR1S, BETA_CR1C_DOT + 1)
ROTOR_STATES = slice(BETA_CR1S, N_STATES)  # integrated with the body: MuJoCo's act
N_ROTOR_STATES = N_STATES - BETA_CR1S


def control_rotor_states(params) -> tuple[str, ...]:
    """The control rotor's states that `params` flies: its flap angles, and their rates where the
    flybar is second order (docs/model.md 10; the first-order one of 10.1 holds the rates)."""
    return ("beta_CR1s", "beta_CR1c") + ("beta_CR1s_dot", "beta_CR1c_dot") * (not params.first_order_control_rotor)


def optional_states(params) -> tuple[str, ...]:
    """The rotor states beyond the flybar that `params` (a `mjheli.physics.params.Params`) flies: the main
    rotor's tip-path plane under first-order flapping, the gyro's state with a gyro. The others
    keep their value (their derivative is 0)."""
    return ("beta_1s", "beta_1c") * params.first_order_flapping + ("r_fb",) * (params.K_gyro > 0.0)


def checked_vector(values, names: tuple[str, ...], what: str) -> np.ndarray:
    """`values` as a float vector of len(names), or an error naming the wrong entries."""
    try:
        vector = np.array(values, dtype=float)
    except (TypeError, ValueError, OverflowError) as error:  # OverflowError: an int beyond the float range
        raise InputError(f"{what} must be {len(names)} numbers {names}, got {values!r} ({error})") from None
    if vector.shape != (len(names),):
        raise InputError(f"{what} must have {len(names)} entries {names}, got shape {vector.shape}")
    bad = ~np.isfinite(vector)
    if bad.any():
        entries = ", ".join(f"{names[i]}={vector[i]}" for i in np.flatnonzero(bad))
        raise NonFiniteError(f"{what} is not finite: {entries}")
    return vector


def checked_state(state) -> np.ndarray:
    return checked_vector(state, STATE_NAMES, "state")


def checked_wind(wind) -> np.ndarray:
    return checked_vector(wind, WIND_NAMES, "wind")


def checked_inputs(inputs, limits: np.ndarray | None = None) -> np.ndarray:
    """The four inputs as a vector; with `limits` (4, 2), an input outside its actuator range is
    refused with its name, value and range (clip first with a controller's `saturate` if that
    is what you want)."""
    vector = checked_vector(inputs, INPUT_NAMES, "inputs")
    if limits is not None:
        outside = (vector < limits[:, 0]) | (vector > limits[:, 1])
        if outside.any():
            entries = ", ".join(
                f"{INPUT_NAMES[i]} = {vector[i]:.6g} outside [{limits[i, 0]:g}, {limits[i, 1]:g}]" for i in np.flatnonzero(outside)
            )
            raise InputError(f"inputs beyond the actuator limits of the parameter file: {entries}")
    return vector


_UNITS = {"u": "m/s", "v": "m/s", "w": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s"}


def divergence(plant: str, time: float, state, cause: str = "", detail: str = "") -> DivergenceError:
    """The `DivergenceError` of a plant that diverged at `time` with (N_STATES,) `state`: one sentence
    naming the worst entry (non-finite first, else the largest velocity, rate or flybar state),
    then `detail`."""
    values = dict(zip(STATE_NAMES, np.asarray(state, dtype=float).tolist()))
    candidates = {name: value for name, value in values.items() if name not in ("x", "y", "z")}
    bad = [name for name, value in candidates.items() if not math.isfinite(value)]
    worst = bad[0] if bad else max(candidates, key=lambda name: abs(candidates[name]))
    unit = _UNITS.get(worst, "rad" if not worst.endswith("_dot") else "rad/s")  # the rotor states are angles
    message = (
        f"the {plant} plant diverged at t = {time:.4f} s: {worst} = {candidates[worst]:.3g} {unit}"
        + (f" ({cause})" if cause else "")
        + ". This usually means a start or input far outside the model's range, or a controller that lost the aircraft."
    )
    return DivergenceError(message, time=time, state=values, detail=detail)


def checked_step_count(n) -> int:
    """A number of physics steps: a whole number >= 1 (an int, or a float or numpy integer that is one)."""
    if isinstance(n, bool) or not isinstance(n, (int, float, np.integer, np.floating)) or not float(n).is_integer() or n < 1:
        raise InputError(f"the number of steps n must be a whole number >= 1, got {n!r}")
    return int(n)


def checked_number(value, what: str) -> float:
    """`value` as a float: a real number (not a bool) within the finite floats, or an InputError
    naming `what` (a Python int of any length compares exactly, so one beyond the floats is refused
    here rather than overflow later)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{what} must be a number, got {value!r}")
    if not -sys.float_info.max <= value <= sys.float_info.max:  # NaN fails too
        raise InputError(f"{what} must be a finite number, got {value!r}")
    return float(value)


def checked_timestep(timestep) -> float:
    """A plant's physics step [s]: a positive, finite number."""
    value = checked_number(timestep, "timestep [s]")
    if not value > 0.0:
        raise InputError(f"timestep must be a positive, finite number of seconds, got {timestep!r}")
    return value
