"""The hand-written Newton-Euler reference model (docs/model.md section 3) with fixed-step RK4.

The derivatives and the RK4 steps are compiled kernels (`mjheli.physics.compiled`); `ReferenceModel`
checks its arguments, runs `rk4_steps` for all n steps at once and turns its status into errors.
"""

from __future__ import annotations

import math

import numpy as np

from mjheli.errors import EulerSingularityError, RotorConvergenceError
from mjheli.physics.compiled import EULER_SINGULAR, NOT_FINITE, OK, ROTOR_DID_NOT_CONVERGE, inline_kernel, kernel
from mjheli.physics.frames import body_to_earth, transposed
from mjheli.physics.helicopter import air_relative, rotor_and_flybar, still
from mjheli.physics.params import R50, Params
from mjheli.physics.rigid_body import COS_THETA_MIN, body_derivatives, check_euler_angles
from mjheli.physics.state import (
    BETA_CR1S,
    N_STATES,
    THETA,
    WIND_SIZE,
    checked_inputs,
    checked_state,
    checked_step_count,
    checked_timestep,
    checked_wind,
    divergence,
)

# Near the 3-2-1 singularity the Euler rates are the body rate times up to 1/|cos theta|: a step
# turns the angles by about h |omega| / |cos theta|, of which h |omega| (1/|cos theta| - 1) is the
# singularity's excess. Measured against the quaternion plant (tests/test_faults.py), tumbling at
# 0.5-2 rad/s through theta = pi/2: they agree to 1e-11 (the cross-model tests' tolerance) while
# the excess stays below 0.01 rad a step, and part beyond it (2e-11 at 0.014, 4e-9 at 0.08).
MAX_EULER_TURN_PER_STEP = 0.01  # rad, the excess turn per step


@kernel
def derivatives_into(pv, with_rotor, s, u, wind, out):
    """Writes the time derivative of state `s` (N_STATES) under inputs `u` and `wind` (6: the air's
    NED velocity and angular velocity) into `out`; returns whether the rotor solve converged
    (always True without the rotor)."""
    if not with_rotor:
        body_derivatives(pv, s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, out)
        out[BETA_CR1S:] = 0.0
        return True
    u_b, v_b, w_b, p_b, q_b, r_b = s[3], s[4], s[5], s[9], s[10], s[11]
    u_a, v_a, w_a, p_a, q_a, r_a = u_b, v_b, w_b, p_b, q_b, r_b
    if not still(wind):
        to_body = transposed(body_to_earth(s[6], s[7], s[8]))
        u_a, v_a, w_a, p_a, q_a, r_a = air_relative(to_body, wind, u_b, v_b, w_b, p_b, q_b, r_b)
    f_x, f_y, f_z, L, M, N, converged = rotor_and_flybar(
        pv, u_b, v_b, w_b, p_b, q_b, r_b, u_a, v_a, w_a, p_a, q_a, r_a, s[BETA_CR1S:], u[0], u[1], u[2], u[3], out[BETA_CR1S:]
    )[:7]
    body_derivatives(pv, s, f_x, f_y, f_z, L, M, N, out)
    return converged


@inline_kernel
def _stage(pv, with_rotor, s, u, wind, out):
    """`derivatives_into` with the status of the stage: OK, ROTOR_DID_NOT_CONVERGE, EULER_SINGULAR."""
    if abs(math.cos(s[7])) < COS_THETA_MIN:
        return EULER_SINGULAR
    return OK if derivatives_into(pv, with_rotor, s, u, wind, out) else ROTOR_DID_NOT_CONVERGE


@inline_kernel
def _advance(s, dt, k, out):
    """out = s + dt k, the state of an RK4 stage."""
    for i in range(N_STATES):
        out[i] = s[i] + dt * k[i]


@kernel
def rk4_steps(pv, with_rotor, state, u, wind, h, n, max_turn, failed):
    """Advance `state` in place by up to n classical RK4 steps of size h under inputs `u` and
    `wind` (6, held like the inputs).

    Returns (status, steps done). On a failure `state` keeps the last good state and `failed`
    holds the offending one: a stage state the rotor could not solve or at the singularity
    itself, or a result that is not finite or whose Euler angles turned by more than `max_turn`
    beyond the body's rotation in the step (see MAX_EULER_TURN_PER_STEP). The stages are
    evaluated in `failed`, which is scratch space until then.
    """
    k1, k2, k3, k4, new = np.empty(N_STATES), np.empty(N_STATES), np.empty(N_STATES), np.empty(N_STATES), np.empty(N_STATES)
    for step in range(n):
        failed[:] = state
        status = _stage(pv, with_rotor, state, u, wind, k1)
        if status == OK:
            _advance(state, 0.5 * h, k1, failed)
            status = _stage(pv, with_rotor, failed, u, wind, k2)
        if status == OK:
            _advance(state, 0.5 * h, k2, failed)
            status = _stage(pv, with_rotor, failed, u, wind, k3)
        if status == OK:
            _advance(state, h, k3, failed)
            status = _stage(pv, with_rotor, failed, u, wind, k4)
        if status != OK:
            return status, step
        finite = True
        for i in range(N_STATES):
            new[i] = state[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            finite = finite and math.isfinite(new[i])
        if not finite:
            failed[:] = new
            return NOT_FINITE, step
        rate = math.sqrt(new[9] ** 2 + new[10] ** 2 + new[11] ** 2)
        if h * rate * (1.0 / abs(math.cos(new[7])) - 1.0) > max_turn:
            failed[:] = new
            return EULER_SINGULAR, step
        state[:] = new
    return OK, n


class ReferenceModel:
    """The R-50 as N_STATES ordinary differential equations, integrated by classical RK4.

    State and inputs as in `mjheli.physics.state`. With ``rotor=False`` the rotors are removed
    (no rotor force or torque, control rotor at rest): a bare rigid body under gravity,
    for rigid-body check cases such as NASA's tumbling brick.
    """

    name = "reference"

    def __init__(self, params: Params = R50, timestep: float = 0.001, *, rotor: bool = True):
        self.params = params
        self.timestep = checked_timestep(timestep)
        self.rotor = rotor
        self._state = np.zeros(N_STATES)
        self._failed = np.zeros(N_STATES)
        self._wind = np.zeros(WIND_SIZE)
        self._time = 0.0

    @property
    def state(self) -> np.ndarray:
        return self._state.copy()

    @property
    def time(self) -> float:
        return self._time

    def reset(self, state) -> None:
        """Start from `state` at time 0, in still air."""
        self._state = checked_state(state)
        self._time = 0.0
        self._wind = np.zeros(WIND_SIZE)

    @property
    def wind(self) -> np.ndarray:
        """The air's motion the plant flies in (a copy): `mjheli.physics.state.WIND_NAMES`."""
        return self._wind.copy()

    def set_wind(self, wind) -> None:
        """Fly the following steps in `wind` (`mjheli.physics.state.WIND_NAMES`), held until set again."""
        self._wind = checked_wind(wind)

    def derivatives(self, state, inputs) -> np.ndarray:
        """The time derivative of `state` under constant `inputs`, in the plant's wind."""
        state, inputs = checked_state(state), checked_inputs(inputs)
        check_euler_angles(float(state[THETA]))
        out = np.empty(N_STATES)
        if not derivatives_into(self.params.vector, self.rotor, state, inputs, self._wind, out):
            raise RotorConvergenceError(f"thrust/inflow/flapping did not converge at state {state.tolist()}, inputs {inputs.tolist()}")
        return out

    def step(self, inputs, n: int = 1) -> np.ndarray:
        """Advance n RK4 steps with `inputs` held; returns the new state (a copy).

        `inputs` must lie within the parameter file's actuator limits. Raises `DivergenceError`
        naming the time and the worst entry if the solution leaves the finite numbers, and
        `EulerSingularityError` when a step would turn the Euler angles by more than
        `MAX_EULER_TURN_PER_STEP` beyond the body's rotation (too close to theta = +-pi/2 for
        its rate); the model then keeps the last good state.
        """
        u = checked_inputs(inputs, self.params.input_limits)
        count = checked_step_count(n)
        h = self.timestep
        status, done = rk4_steps(self.params.vector, self.rotor, self._state, u, self._wind, h, count, MAX_EULER_TURN_PER_STEP,
                                 self._failed)
        for _ in range(done):
            self._time += h
        if status != OK:
            self._raise(status)
        return self._state.copy()

    def adopt(self, state: np.ndarray, steps: int, status: int, failed: np.ndarray) -> None:
        """Take over the outcome of a compiled loop (`mjheli.flights.closed_loop`) that ran `steps` RK4
        steps of this model from its state: the state it reached, the time, and its failure."""
        self._state = np.array(state, dtype=float)
        for _ in range(steps):
            self._time += self.timestep
        if status != OK:
            self._failed[:] = failed
            self._raise(status)

    def _raise(self, status: int) -> None:
        h, failed = self.timestep, self._failed
        if status == ROTOR_DID_NOT_CONVERGE:
            cause = "the rotor model met an impossible state within the step"
            raise divergence(self.name, self._time, self._state, cause=cause, detail=f"stage state {failed.tolist()}")
        if status == NOT_FINITE:
            raise divergence(self.name, self._time + h, failed)
        theta = float(failed[THETA])
        if abs(math.cos(theta)) < COS_THETA_MIN:
            check_euler_angles(theta)
        turn = h * math.sqrt(failed[9] ** 2 + failed[10] ** 2 + failed[11] ** 2) * (1.0 / abs(math.cos(theta)) - 1.0)
        raise EulerSingularityError(
            f"the reference model reached theta = {theta:.6f} rad at t = {self._time + h:.4f} s, too close to "
            f"the 3-2-1 Euler singularity for its rates: a step turns the Euler angles {turn:.3g} rad more than the "
            f"body (limit {MAX_EULER_TURN_PER_STEP}), beyond which it no longer matches the quaternion plant; "
            "fly this on the MuJoCo plant"
        )
