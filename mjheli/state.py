"""The state and input layouts, named once and checked at every public boundary."""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError, NonFiniteError

STATE_NAMES = (
    "x", "y", "z",  # EF position [m], z down
    "u", "v", "w",  # BF velocity [m/s]
    "phi", "theta", "psi",  # 3-2-1 Euler angles [rad]
    "p", "q", "r",  # BF angular rates [rad/s]
    "beta_CR1s", "beta_CR1c", "beta_CR1s_dot", "beta_CR1c_dot",  # control-rotor flapping [rad, rad/s]
)
INPUT_NAMES = ("u_lat", "u_long", "u_col", "u_ped")  # [rad, rad, rad, N]; ranges: Params.input_limits

(X, Y, Z, U, V, W, PHI, THETA, PSI, P, Q, R,
 BETA_CR1S, BETA_CR1C, BETA_CR1S_DOT, BETA_CR1C_DOT) = range(16)
U_LAT, U_LONG, U_COL, U_PED = range(4)

POSITION = slice(X, Z + 1)
VELOCITY = slice(U, W + 1)
EULER = slice(PHI, PSI + 1)
RATES = slice(P, R + 1)
CONTROL_ROTOR = slice(BETA_CR1S, BETA_CR1C_DOT + 1)


def checked_vector(values, names: tuple[str, ...], what: str) -> np.ndarray:
    """`values` as a float vector of len(names), or an error naming the wrong entries."""
    vector = np.array(values, dtype=float)
    if vector.shape != (len(names),):
        raise InputError(f"{what} must have {len(names)} entries {names}, got shape {vector.shape}")
    bad = ~np.isfinite(vector)
    if bad.any():
        entries = ", ".join(f"{names[i]}={vector[i]}" for i in np.flatnonzero(bad))
        raise NonFiniteError(f"{what} is not finite: {entries}")
    return vector


def checked_state(state) -> np.ndarray:
    return checked_vector(state, STATE_NAMES, "state")


def checked_inputs(inputs) -> np.ndarray:
    return checked_vector(inputs, INPUT_NAMES, "inputs")


def checked_timestep(timestep) -> float:
    """A plant's physics step [s]: a positive, finite number."""
    value = float(timestep)
    if not (math.isfinite(value) and value > 0.0):
        raise InputError(f"timestep must be a positive, finite number of seconds, got {timestep!r}")
    return value
