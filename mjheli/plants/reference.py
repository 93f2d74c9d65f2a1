"""The hand-written Newton-Euler reference model (docs/model.md section 3) with fixed-step RK4.

The derivatives and the RK4 steps are compiled kernels (`mjheli.physics.compiled`); `ReferenceModel`
checks its arguments, runs `rk4_steps` for all n steps at once and turns its status into errors.

The reference model is airborne only: it cross-checks the rotor and the rigid body, and models no
contact (docs/model.md 18.3). Over a ground (`set_ground`) it feels the rotor's ground effect and
stops with `GroundError` at the end of the first step in which a skid reaches the ground.
"""

from __future__ import annotations

import math

import numpy as np

from mjheli.errors import EulerSingularityError, GroundError, RotorConvergenceError
from mjheli.physics.compiled import EULER_SINGULAR, GROUNDED, NOT_FINITE, OK, ROTOR_DID_NOT_CONVERGE, inline_kernel, kernel
from mjheli.physics.frames import body_to_earth, transposed
from mjheli.physics.helicopter import air_relative, rotor_and_flybar, still
from mjheli.physics.params import R50, Params
from mjheli.physics.rigid_body import COS_THETA_MIN, body_derivatives, check_euler_angles
from mjheli.physics.rotor import hub_height
from mjheli.physics.state import (
    BETA_CR1S,
    N_STATES,
    PHI,
    THETA,
    WIND_SIZE,
    Z,
    checked_inputs,
    checked_state,
    checked_step_count,
    checked_timestep,
    checked_wind,
    divergence,
)
from mjheli.plants.ground import SKID_ENDS, SKID_RADIUS, checked_ground

# Near the 3-2-1 singularity the Euler rates are the body rate times up to 1/|cos theta|: a step
# turns the angles by about h |omega| / |cos theta|, of which h |omega| (1/|cos theta| - 1) is the
# singularity's excess. Measured against the quaternion plant (tests/test_faults.py), tumbling at
# 0.5-2 rad/s through theta = pi/2: they agree to 1e-11 (the cross-model tests' tolerance) while
# the excess stays below 0.01 rad a step, and part beyond it (2e-11 at 0.014, 4e-9 at 0.08).
MAX_EULER_TURN_PER_STEP = 0.01  # rad, the excess turn per step


@kernel
def derivatives_into(pv, with_rotor, s, u, wind, ground, out):
    """Writes the time derivative of state `s` (N_STATES) under inputs `u` and `wind` (6: the air's
    NED velocity and angular velocity) over a ground at NED z `ground` (inf: none; the rotor's
    ground effect) into `out`; returns whether the rotor solve converged (always True without the
    rotor)."""
    if not with_rotor:
        body_derivatives(pv, s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, out)
        out[BETA_CR1S:] = 0.0
        return True
    u_b, v_b, w_b, p_b, q_b, r_b = s[3], s[4], s[5], s[9], s[10], s[11]
    u_a, v_a, w_a, p_a, q_a, r_a = u_b, v_b, w_b, p_b, q_b, r_b
    if not still(wind):
        to_body = transposed(body_to_earth(s[6], s[7], s[8]))
        u_a, v_a, w_a, p_a, q_a, r_a = air_relative(to_body, wind, u_b, v_b, w_b, p_b, q_b, r_b)
    height = hub_height(pv, ground, s[Z], s[PHI], s[THETA])
    f_x, f_y, f_z, L, M, N, converged = rotor_and_flybar(
        pv, u_b, v_b, w_b, p_b, q_b, r_b, u_a, v_a, w_a, p_a, q_a, r_a, s[BETA_CR1S:], u[0], u[1], u[2], u[3], height, out[BETA_CR1S:]
    )[:7]
    body_derivatives(pv, s, f_x, f_y, f_z, L, M, N, out)
    return converged


@inline_kernel
def _stage(pv, with_rotor, s, u, wind, ground, out):
    """`derivatives_into` with the status of the stage: OK, ROTOR_DID_NOT_CONVERGE, EULER_SINGULAR."""
    if abs(math.cos(s[7])) < COS_THETA_MIN:
        return EULER_SINGULAR
    return OK if derivatives_into(pv, with_rotor, s, u, wind, ground, out) else ROTOR_DID_NOT_CONVERGE


@inline_kernel
def _advance(s, dt, k, out):
    """out = s + dt k, the state of an RK4 stage."""
    for i in range(N_STATES):
        out[i] = s[i] + dt * k[i]


@kernel
def rk4_steps(pv, with_rotor, state, u, wind, ground, h, n, max_turn, failed):
    """Advance `state` in place by up to n classical RK4 steps of size h under inputs `u` and
    `wind` (6, held like the inputs), over a ground at NED z `ground` that only the rotor's ground
    effect feels (inf: none; `rk4_steps_over_ground` stops at it).

    Returns (status, steps done). On a failure `state` keeps the last good state and `failed`
    holds the offending one: a stage state the rotor could not solve or at the singularity
    itself, or a result that is not finite or whose Euler angles turned by more than `max_turn`
    beyond the body's rotation in the step (see MAX_EULER_TURN_PER_STEP). The stages are
    evaluated in `failed`, which is scratch space until then.
    """
    k1, k2, k3, k4, new = np.empty(N_STATES), np.empty(N_STATES), np.empty(N_STATES), np.empty(N_STATES), np.empty(N_STATES)
    for step in range(n):
        failed[:] = state
        status = _stage(pv, with_rotor, state, u, wind, ground, k1)
        if status == OK:
            _advance(state, 0.5 * h, k1, failed)
            status = _stage(pv, with_rotor, failed, u, wind, ground, k2)
        if status == OK:
            _advance(state, 0.5 * h, k2, failed)
            status = _stage(pv, with_rotor, failed, u, wind, ground, k3)
        if status == OK:
            _advance(state, h, k3, failed)
            status = _stage(pv, with_rotor, failed, u, wind, ground, k4)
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


@inline_kernel
def lowest_skid_point(state, ends, radius):
    """The NED z [m] of the lowest point of the skids (capsules between `ends`, FRD (n, 3) from the
    COG, of `radius`) at `state`: the lowest of the end spheres, whose lowest point is `radius` below
    its centre."""
    sf, cf, st, ct = math.sin(state[PHI]), math.cos(state[PHI]), math.sin(state[THETA]), math.cos(state[THETA])
    lowest = -math.inf
    for i in range(ends.shape[0]):
        lowest = max(lowest, -st * ends[i, 0] + sf * ct * ends[i, 1] + cf * ct * ends[i, 2])  # row 3 of R_sb (4.8)
    return state[Z] + lowest + radius


@kernel
def rk4_steps_over_ground(pv, with_rotor, state, u, wind, ground, ends, radius, h, n, max_turn, failed):
    """`rk4_steps` over a ground at NED z `ground`, stopping with GROUNDED after the first step at
    whose end the skids' lowest point (`lowest_skid_point`) is at or below it. Returns (status,
    steps done); the state is that step's."""
    for step in range(n):
        status, _ = rk4_steps(pv, with_rotor, state, u, wind, ground, h, 1, max_turn, failed)
        if status != OK:
            return status, step
        if lowest_skid_point(state, ends, radius) >= ground:
            return GROUNDED, step + 1
    return OK, n


class ReferenceModel:
    """The R-50 as N_STATES ordinary differential equations, integrated by classical RK4.

    State and inputs as in `mjheli.physics.state`. With ``rotor=False`` the rotors are removed
    (no rotor force or torque, control rotor at rest): a bare rigid body under gravity,
    for rigid-body check cases such as NASA's tumbling brick. Airborne only: over a ground
    (`set_ground`) a step raises `GroundError` when a skid reaches it.
    """

    name = "reference"
    models_contact = False  # airborne only: GroundError where a skid reaches the ground (`set_ground`)

    def __init__(self, params: Params = R50, timestep: float = 0.001, *, rotor: bool = True):
        self.params = params
        self.timestep = checked_timestep(timestep)
        self.rotor = rotor
        self._state = np.zeros(N_STATES)
        self._failed = np.zeros(N_STATES)
        self._wind = np.zeros(WIND_SIZE)
        self._ground: float | None = None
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

    @property
    def ground(self) -> float | None:
        """The ground's NED height [m] (positive down), or None: no ground."""
        return self._ground

    def set_ground(self, z) -> None:
        """Fly over a ground at NED height `z` [m] (positive down: 10.0 is 10 m below the start), or
        with None in free air (the default). Held across `reset` until set again.

        The reference model has no contact model (docs/model.md 18.3): the rotor feels the ground
        where the parameter file turns the ground effect on, and `step` raises `GroundError` at the
        end of the first physics step in which the skids' lowest point (the capsules of
        models/r50.xml, `mjheli.plants.ground.SKID_ENDS`) is at or below the ground.
        """
        self._ground = checked_ground(z)

    def _ground_z(self) -> float:
        return math.inf if self._ground is None else self._ground

    def derivatives(self, state, inputs) -> np.ndarray:
        """The time derivative of `state` under constant `inputs`, in the plant's wind and over its ground."""
        state, inputs = checked_state(state), checked_inputs(inputs)
        check_euler_angles(float(state[THETA]))
        out = np.empty(N_STATES)
        if not derivatives_into(self.params.vector, self.rotor, state, inputs, self._wind, self._ground_z(), out):
            raise RotorConvergenceError(f"thrust/inflow/flapping did not converge at state {state.tolist()}, inputs {inputs.tolist()}")
        return out

    def step(self, inputs, n: int = 1) -> np.ndarray:
        """Advance n RK4 steps with `inputs` held; returns the new state (a copy).

        `inputs` must lie within the parameter file's actuator limits. Raises `DivergenceError`
        naming the time and the worst entry if the solution leaves the finite numbers, and
        `EulerSingularityError` when a step would turn the Euler angles by more than
        `MAX_EULER_TURN_PER_STEP` beyond the body's rotation (too close to theta = +-pi/2 for
        its rate); the model then keeps the last good state. Over a ground, raises `GroundError`
        (its time and descent speed) at the end of the step in which a skid reaches it, and keeps
        that state.
        """
        u = checked_inputs(inputs, self.params.input_limits)
        count = checked_step_count(n)
        h, pv = self.timestep, self.params.vector
        if self._ground is None:
            status, done = rk4_steps(pv, self.rotor, self._state, u, self._wind, math.inf, h, count, MAX_EULER_TURN_PER_STEP, self._failed)
        else:
            status, done = rk4_steps_over_ground(pv, self.rotor, self._state, u, self._wind, self._ground, SKID_ENDS, SKID_RADIUS, h,
                                                 count, MAX_EULER_TURN_PER_STEP, self._failed)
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
        if status == GROUNDED:
            speed = float(np.dot(body_to_earth(*self._state[6:9])[6:9], self._state[3:6]))  # NED z velocity (4.8)
            lowest = lowest_skid_point(self._state, SKID_ENDS, SKID_RADIUS)
            raise GroundError(
                f"the reference model's skids reached the ground (NED z = {self._ground:g} m) at t = {self._time:.4f} s, "
                f"descending at {speed:.3g} m/s (lowest skid point z = {lowest:.4f} m): it models no contact; "
                "fly landings on the MuJoCo plant",
                time=self._time, speed=speed,
            )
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
