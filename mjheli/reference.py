"""The hand-written Newton-Euler reference model (docs/model.md section 3) with fixed-step RK4."""

from __future__ import annotations

import math

import numpy as np

from .errors import EulerSingularityError, RotorConvergenceError
from .helicopter import rotor_step
from .params import R50, Params
from .rigid_body import rigid_body_derivatives
from .state import THETA, P, Q, R, checked_inputs, checked_state, checked_step_count, checked_timestep, divergence

# Near the 3-2-1 singularity the Euler rates are the body rate times up to 1/|cos theta|: a step
# turns the angles by about h |omega| / |cos theta|, of which h |omega| (1/|cos theta| - 1) is the
# singularity's excess. Measured against the quaternion plant (tests/test_faults.py), tumbling at
# 0.5-2 rad/s through theta = pi/2: they agree to 1e-11 (the cross-model tests' tolerance) while
# the excess stays below 0.01 rad a step, and part beyond it (2e-11 at 0.014, 4e-9 at 0.08).
MAX_EULER_TURN_PER_STEP = 0.01  # rad, the excess turn per step


_ZERO = (0.0, 0.0, 0.0)


class ReferenceModel:
    """The R-50 as 16 ordinary differential equations, integrated by classical RK4.

    State and inputs as in `mjheli.state`. With ``rotor=False`` the rotors are removed
    (no rotor force or torque, control rotor at rest): a bare rigid body under gravity,
    for rigid-body check cases such as NASA's tumbling brick.
    """

    name = "reference"

    def __init__(self, params: Params = R50, timestep: float = 0.001, *, rotor: bool = True):
        self.params = params
        self.timestep = checked_timestep(timestep)
        self.rotor = rotor
        self._state = np.zeros(16)
        self._time = 0.0

    @property
    def state(self) -> np.ndarray:
        return self._state.copy()

    @property
    def time(self) -> float:
        return self._time

    def reset(self, state) -> None:
        self._state = checked_state(state)
        self._time = 0.0

    def derivatives(self, state, inputs) -> np.ndarray:
        """The 16-vector time derivative of `state` under constant `inputs`."""
        return np.array(self._derivatives(checked_state(state).tolist(), checked_inputs(inputs).tolist()))

    def _derivatives(self, s: list[float], inputs: list[float]) -> list[float]:
        params = self.params
        if not self.rotor:
            return [*rigid_body_derivatives(params, s[:12], _ZERO, _ZERO), 0.0, 0.0, 0.0, 0.0]
        step = rotor_step(params, (*s[3:6], *s[9:12]), s[12:16], inputs)
        body = rigid_body_derivatives(params, s[:12], step.rotor.force, step.rotor.torque)
        return [*body, *step.control_rotor_rates]

    def step(self, inputs, n: int = 1) -> np.ndarray:
        """Advance n RK4 steps with `inputs` held; returns the new state (a copy).

        `inputs` must lie within the parameter file's actuator limits. Raises `DivergenceError`
        naming the time and the worst entry if the solution leaves the finite numbers, and
        `EulerSingularityError` when a step would turn the Euler angles by more than
        `MAX_EULER_TURN_PER_STEP` (too close to theta = +-pi/2 for its rate); the model then
        keeps the last good state.
        """
        u = checked_inputs(inputs, self.params.input_limits).tolist()
        h = self.timestep
        f = self._derivatives
        for _ in range(checked_step_count(n)):
            s = self._state.tolist()
            try:
                k1 = f(s, u)
                k2 = f([a + 0.5 * h * b for a, b in zip(s, k1)], u)
                k3 = f([a + 0.5 * h * b for a, b in zip(s, k2)], u)
                k4 = f([a + h * b for a, b in zip(s, k3)], u)
            except (OverflowError, RotorConvergenceError) as error:  # an absurd stage state
                cause = "the rotor model met an impossible state within the step"
                raise divergence(self.name, self._time, s, cause=cause, detail=str(error)) from error
            s = [a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
            if not all(map(math.isfinite, s)):
                raise divergence(self.name, self._time + h, s)
            turn = h * math.sqrt(s[P] ** 2 + s[Q] ** 2 + s[R] ** 2) * (1.0 / abs(math.cos(s[THETA])) - 1.0)
            if turn > MAX_EULER_TURN_PER_STEP:
                raise EulerSingularityError(
                    f"the reference model reached theta = {s[THETA]:.6f} rad at t = {self._time + h:.4f} s, too close to "
                    f"the 3-2-1 Euler singularity for its rates: a step turns the Euler angles {turn:.3g} rad more than the "
                    f"body (limit {MAX_EULER_TURN_PER_STEP}), beyond which it no longer matches the quaternion plant; "
                    "fly this on the MuJoCo plant"
                )
            self._state = np.array(s)
            self._time += h
        return self._state.copy()
