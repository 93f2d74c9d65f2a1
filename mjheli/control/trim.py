"""Hover trim: the inputs and attitude that hold the helicopter still (docs/model.md sections 4-10)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares

from mjheli.errors import TrimError
from mjheli.physics.params import R50, Params
from mjheli.physics.state import INPUT_NAMES, N_STATES, STATE_NAMES, U_COL, U_PED, U, optional_states
from mjheli.plants.reference import ReferenceModel

# Trimmed quantities: the four inputs, roll, pitch and the flybar's resting flap (and the rotor
# states that the parameter file flies, `optional_states`).
_UNKNOWNS = ("u_lat", "u_long", "u_col", "u_ped", "phi", "theta", "beta_CR1s", "beta_CR1c")
_BALANCED = slice(U, None)  # body accelerations, Euler rates, rate derivatives, rotor states


class TrimResult(NamedTuple):
    inputs: np.ndarray  # (4,) u_lat, u_long, u_col, u_ped
    state: np.ndarray  # (N_STATES,) hover state at the origin, psi = 0
    residual: float  # max |d/dt| of velocity, attitude, rates and flybar states at the trim


def trim(params: Params = R50, *, tolerance: float = 1e-12) -> TrimResult:
    """Hover with zero velocity and rates and the control rotor at rest.

    Solves the unknowns of `_UNKNOWNS` (with the optional rotor states) so that every derivative
    but the position's vanishes. The tail rotor pushes left, so the trim rolls slightly right and tilts the
    rotor disc against it; the collective lands on the report's 0.1026 rad. Every failure is a
    TrimError that names the helicopter (`params.label`) and says that no hover trim exists.
    """
    model = ReferenceModel(params)
    unknowns = _UNKNOWNS + optional_states(params)
    trimmed = [STATE_NAMES.index(name) for name in unknowns[len(INPUT_NAMES):]]

    def assemble(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        inputs = z[:4]
        state = np.zeros(N_STATES)
        state[trimmed] = z[4:]
        return state, inputs

    def residual(z: np.ndarray) -> np.ndarray:
        state, inputs = assemble(z)
        return model.derivatives(state, inputs)[_BALANCED]

    start = np.zeros(len(unknowns))
    start[U_COL] = 0.1
    if params.blade_element_tail_rotor:  # its still-air thrust grows like pitch^2: no slope at 0
        start[U_PED] = 0.1 * params.u_ped_max
    failed = f"no hover trim exists for {params.label}"
    try:  # a search that fails overflows on its way, quietly: the residual check below judges where it ended
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            solution = least_squares(residual, start, xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm")
            worst = float(np.max(np.abs(residual(solution.x))))
    except (ValueError, ArithmeticError) as error:  # scipy's on non-finite residuals; the rotor model's own
        raise TrimError(f"{failed}: the trim search failed ({error}); check the mass, air density and rotor "
                        "parameters of the file") from None
    state, inputs = assemble(solution.x)
    if not worst < tolerance:
        values = ", ".join(f"{name} = {value:.6g}" for name, value in zip(INPUT_NAMES, inputs))
        raise TrimError(f"{failed}: hover trim did not converge: largest derivative {worst:.3g} ({values})")
    for name, value, (lower, upper) in zip(INPUT_NAMES, inputs, params.input_limits):
        if not lower <= value <= upper:
            raise TrimError(
                f"{failed}: this helicopter cannot hover: trim needs {name} = {value:.6g}, outside its actuator range "
                f"[{lower:g}, {upper:g}] (check the mass, air density and rotor parameters of the file)"
            )
    return TrimResult(inputs=inputs, state=state, residual=worst)
