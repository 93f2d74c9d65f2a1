"""The hover controller at run time: a `ControllerDesign` plus the estimate and the integrators.

Every SAMPLE_TIME call `command(measurement)` with the measured outputs (MEASUREMENT_NAMES:
u, v, w, p, q, r, psi; absolute values), or `update(t, observation)` as any controller
(`mjheli.control.interface.Controller`), and hold `saturate()` of the returned command until the
next call. The design (gains, models, choices) is `mjheli.control.design`; this object holds nothing
but the state that changes while flying. One sample is the compiled kernel `update_into`, which
the compiled closed loops (`mjheli.flights.closed_loop`) call too.
"""

from __future__ import annotations

import math

import numpy as np

from mjheli.control.design import REFERENCE_NAMES, SAMPLE_TIME, ControllerDesign, ScheduledDesign, make_design
from mjheli.control.interface import OBSERVED_MEASUREMENT
from mjheli.errors import InputError
from mjheli.physics.compiled import kernel
from mjheli.physics.params import R50, Params
from mjheli.physics.state import INPUT_NAMES, MEASUREMENT_NAMES, checked_vector

__all__ = ["NO_REFERENCE", "SAMPLE_TIME", "HoverController"]

_PSI = MEASUREMENT_NAMES.index("psi")
# The largest |measurement| `update` takes (m/s, rad/s, rad): a thousand times beyond anything a
# helicopter flies, and small enough that no gain times it overflows (1e308 gave -inf commands).
MAX_MEASUREMENT = 1e6
NO_REFERENCE = np.zeros(len(REFERENCE_NAMES))  # fly the fed errors alone (read-only in the kernels)


@kernel
def predict_into(a, x_hat, y, u, reference):
    """Advance the predictor `x_hat` in place with output and applied input, both deviations (10.38):
    x^(k+1) = Phi x^(k) + Gamma u(k) + Gamma_d d + K (y(k) - H x^(k)) [+ Gamma_c c(y)] - Gamma_ref r.

    c(y) = (-q w + r v, p w - r u, -p v + q u) from the measured velocities' and rates' deviations
    from the operating point, where the design feeds them (`a.coriolis`, the derived design): at
    u = 14 m/s or w = 60 m/s these products are metres per second squared, and a predictor
    without them explains them away as a wrong roll or pitch. About a steady flight with no
    rates (the trims the designs are made at) the products of the full velocities and rates are
    these plus terms linear in y, which the linear model holds; at hover, where the operating
    velocity and rates are 0, they are the products of the measured values. r is the reference
    manoeuvre (REFERENCE_NAMES, of which the first four act here): where the fed velocities and
    heading are errors against an accelerating velocity and a turning heading, the errors'
    derivatives are the helicopter's less these, a known input. `a` is `ControllerDesign.arrays`.
    """
    n, m = x_hat.shape[0], y.shape[0]
    innovation = np.empty(m)
    for i in range(m):
        total = y[i]
        for j in range(n):
            total -= a.H[i, j] * x_hat[j]
        innovation[i] = total
    c0 = c1 = c2 = 0.0
    if a.coriolis:
        u_b, v_b, w_b, p, q, r = y[0], y[1], y[2], y[3], y[4], y[5]
        c0, c1, c2 = -q * w_b + r * v_b, p * w_b - r * u_b, -p * v_b + q * u_b
    following = np.empty(n)
    for i in range(n):
        total = a.Gamma_d[i] * a.K_dist + a.Gamma_coriolis[i, 0] * c0 + a.Gamma_coriolis[i, 1] * c1 + a.Gamma_coriolis[i, 2] * c2
        for j in range(n):
            total += a.Phi[i, j] * x_hat[j]
        for j in range(u.shape[0]):
            total += a.Gamma[i, j] * u[j]
        for j in range(m):
            total += a.K[i, j] * innovation[j]
        for j in range(a.Gamma_reference.shape[1]):
            total -= a.Gamma_reference[i, j] * reference[j]
        following[i] = total
    x_hat[:] = following


@kernel
def update_into(a, x_hat, x_i, started, measurement, reference, commanded, applied):
    """One controller sample: writes u(k) (absolute, before saturation) to `commanded` and its
    saturation to `applied`, then advances integrators and predictor to k + 1 in place.

    `reference` (REFERENCE_NAMES: body accelerations, heading rate and their rates; zeros for
    none) is flown as the state x_ref and input u_ref of `feedforward_matrix`:
    u = u_op + u_ref - L_x clip(x^ - x_ref) - L_d d - L_i x_i, so that an asked acceleration is
    flown as the attitude that gives it rather than left to the velocity errors to build up; the
    predictor takes it as a known input (`predict_into`). Zeros leave every float as without it.

    With the design's anti-windup the integrators hold while any input saturates (conditional
    integration); otherwise they keep charging during the long saturated recoveries of Table
    11.5 and overshoot once the helicopter is back near hover. A design that starts from the
    measurement sets the measured states of the estimate at the first sample (`started` False).
    The regulator acts on the estimate clipped to the design's `feedback_limits` and the
    integrators charge with the output clipped to its `integral_limits` (the governed design's
    bounds; unbounded in the others, where clipping leaves every value as it is).
    """
    y = measurement - a.operating_outputs
    y[6] = (y[6] + math.pi) % (2.0 * math.pi) - math.pi  # heading error the short way round
    n, m = x_hat.shape[0], y.shape[0]
    x_ref, u_ref = np.zeros(n), np.zeros(commanded.shape[0])
    for j in range(reference.shape[0]):
        for i in range(n):
            x_ref[i] += a.reference_states[i, j] * reference[j]
        for k in range(commanded.shape[0]):
            u_ref[k] += a.reference_inputs[k, j] * reference[j]
    if a.starts_from_measurement and not started:
        for i in range(m):  # H picks states: x^ += H'(y - H x^)
            for j in range(n):
                if a.H[i, j] != 0.0:
                    x_hat[j] += a.H[i, j] * (y[i] - x_hat[j])
    saturated = False
    for k in range(commanded.shape[0]):
        total = a.operating_inputs[k] + u_ref[k] - a.L_d[k] * a.K_dist
        for j in range(n):
            total -= a.L_x[k, j] * min(max(x_hat[j] - x_ref[j], a.feedback_limits[j, 0]), a.feedback_limits[j, 1])
        for j in range(x_i.shape[0]):
            total -= a.L_i[k, j] * x_i[j]
        commanded[k] = total
        applied[k] = min(max(total, a.input_limits[k, 0]), a.input_limits[k, 1])
        saturated = saturated or applied[k] != total
    if not (a.anti_windup and saturated):
        for j in range(x_i.shape[0]):
            x_i[j] -= min(max(y[a.integrated[j]], a.integral_limits[j, 0]), a.integral_limits[j, 1])  # (10.28)
    predict_into(a, x_hat, y, applied - a.operating_inputs, reference)


def _bounded(values, names: tuple[str, ...], what: str, units: str) -> np.ndarray:
    """`values` as a finite vector within +-MAX_MEASUREMENT, or an InputError naming the entries beyond."""
    vector = checked_vector(values, names, what)
    beyond = np.flatnonzero(np.abs(vector) > MAX_MEASUREMENT)
    if beyond.size:
        entries = ", ".join(f"{names[i]} = {vector[i]:.6g}" for i in beyond)
        raise InputError(f"{what} out of range: {entries}; each entry ({units}) must be within +-{MAX_MEASUREMENT:g}")
    return vector


class HoverController:
    """Discrete LQ + disturbance + integral + Kalman-predictor hover controller (chapter 10).

    Parameters
    ----------
    design : "derived", "paper", "governed", "scheduled" or a ControllerDesign
        A registered design name (`mjheli.control.design.DESIGNS`), made for `params`, or a design;
        a scheduled one flies about the flight `operate_at` sets (hover until then).
    params : Params
        Helicopter parameters a named design is made for (ignored for a ready design).

    `estimate` is the predictor's state, absolute (operating point added back), named by
    `estimate_names`; `integrators` the x_i of (10.28).
    """

    def __init__(self, design: str | ControllerDesign = "derived", params: Params = R50):
        self.spec: ControllerDesign = make_design(design, params) if isinstance(design, str) else design
        self.reset()

    # the design's name and parts, for callers that knew the controller before the split
    @property
    def design(self) -> str:
        return self.spec.name

    @property
    def model(self):
        return self.spec.model

    @property
    def plant(self):
        return self.spec.plant

    @property
    def L(self) -> np.ndarray:
        return self.spec.L

    @property
    def K(self) -> np.ndarray:
        return self.spec.K

    @property
    def estimate_names(self) -> tuple[str, ...]:
        return self.spec.state_names

    @property
    def estimate(self) -> np.ndarray:
        return self._x_hat + self._arrays.estimate_offset

    @property
    def started(self) -> bool:
        """Whether a measurement has been taken since the last reset (the estimate means something)."""
        return self._started

    @property
    def integrators(self) -> np.ndarray:
        """x_i of (10.28), one per name in `spec.weights.integrated`."""
        return self._x_i.copy()

    @property
    def scheduled(self) -> bool:
        """Whether the design is a schedule of designs over steady flights (`operate_at` moves its operating point)."""
        return isinstance(self.spec, ScheduledDesign)

    @property
    def operating_point(self) -> np.ndarray:
        """The operating point of each estimated state (`estimate_names`), absolute: the trim flown about."""
        return self._arrays.estimate_offset

    def reset(self) -> None:
        """Estimate at the design's operating point (a scheduled design's: hover), integrators empty."""
        self._arrays, self._flight = self.spec.arrays, (0.0, 0.0)
        self._x_hat = np.zeros(len(self.spec.state_names))
        self._x_i = np.zeros(len(self.spec.integrated))
        self._started = False

    def operate_at(self, speed: float, climb: float) -> None:
        """Fly a scheduled design about its designs interpolated at horizontal airspeed `speed` and
        climb `climb` [m/s] (`ScheduledDesign.arrays_at`) from the next sample on; InputError for a
        design that is not scheduled, or beyond its grid.

        Bumpless: the estimate is carried over absolute, its deviation taken from the new
        operating point, except the measured velocities' (u, v, w): the operating velocity is the
        one asked (`mjheli.flights.mission`), whose changes the predictor already follows as the
        reference's known input, so their deviations carry over as they are. The integrators are
        kept. Every array is continuous in the flight asked, so the command moves by O(step) when
        the operating point moves by a step, and not at all across a grid point."""
        if not self.scheduled:
            raise InputError(f"the {self.spec.name} design has one operating point: operating points are the scheduled design's")
        if (speed, climb) == self._flight:
            return
        arrays = self.spec.arrays_at(speed, climb)
        self._flight = (speed, climb)
        shift = self._arrays.estimate_offset - arrays.estimate_offset
        shift[[self.spec.model.index(name) for name in ("u", "v", "w")]] = 0.0
        self._x_hat += shift
        self._arrays = arrays

    def saturate(self, inputs) -> np.ndarray:
        """Clip the four finite inputs to the actuator ranges of the design's parameter file (Table 9.1)."""
        limits = self.spec.input_limits
        return np.clip(checked_vector(inputs, INPUT_NAMES, "inputs"), limits[:, 0], limits[:, 1])

    sample_time = SAMPLE_TIME  # s: the report's 20 ms (`mjheli.control.interface.Controller`)

    @property
    def name(self) -> str:
        return self.spec.name

    def update(self, t: float, observation) -> np.ndarray:
        """`mjheli.control.interface.Controller`'s update: `command` from the seven measured outputs
        of the observation (OBSERVATION_NAMES); `t` is not needed."""
        return self.command(np.asarray(observation, dtype=float)[OBSERVED_MEASUREMENT])

    def command(self, measurement, reference=None) -> np.ndarray:
        """One sample (`update_into`): the command u(k), absolute and before saturation, from the
        measurement at k (MEASUREMENT_NAMES) and the reference manoeuvre (REFERENCE_NAMES: body
        accelerations [m/s^2], heading rate [rad/s] and their rates; None: none); then integrators
        and predictor advance to k + 1. An entry beyond MAX_MEASUREMENT is refused, leaving the
        controller as it was."""
        y = _bounded(measurement, MEASUREMENT_NAMES, "measurement", "m/s, rad/s, rad")
        asked = NO_REFERENCE if reference is None else _bounded(reference, REFERENCE_NAMES, "reference", "m/s^2, rad/s, m/s^3, rad/s^2")
        commanded, applied = np.empty(4), np.empty(4)
        update_into(self._arrays, self._x_hat, self._x_i, self._started, y, asked, commanded, applied)
        self._started = True
        return commanded

    def predict(self, y: np.ndarray, u: np.ndarray) -> None:
        """Advance the predictor with output and applied input, both deviations (`predict_into`), no reference."""
        predict_into(self._arrays, self._x_hat, np.asarray(y, dtype=float), np.asarray(u, dtype=float), NO_REFERENCE)
