"""Controller designs: the frozen result of designing the report's hover controller (chapter 10).

LQ feedback on a Kalman predictor's estimate, a known constant disturbance and integral action,
sampled at 20 ms with a zero-order hold. Design model, in deviations from an operating point,
state z = [x; d; x_i] as in the report's extmat_int_dist.m:

    x(k+1)   = Phi x(k) + Gamma u(k) + Gamma_d d     plant (ZOH of the linear model)
    d(k+1)   = d(k)                                  known disturbance on v' (10.9)-(10.11)
    x_i(k+1) = x_i(k) - H_i x(k)                     integral action (10.28)
    u(k)     = -L z(k) = -L_x x^(k) - L_d d - L_i x_i(k)                        (10.32)

minimising sum z'Q1 z + u'Q2 u with Q1 = diag(Q1s, Q1d, Q1i) (10.47)-(10.49). The state x is
not measured: x^ comes from the one-step Kalman predictor (10.38)-(10.41)

    x^(k+1) = Phi x^(k) + Gamma u_applied(k) + Gamma_d d + K (y(k) - H x^(k)).

The designs:

- ``"paper"``: the report's published model (8.64)-(8.67), its weights, K_dist = -0.1226
  (twice the model's -0.0616, docs/model.md 12.3), operating point u_col = 0.1026 rad, integrators
  on all seven outputs, no anti-windup.
- ``"paper-simulink"`` and ``"paper-heading"`` (`PAPER_VARIANTS`): the paper design's gains flown
  with other integral gains, as the report's simulations evidently flew it (docs/model.md 17): its
  integral gains times the sample time (a Simulink integrator), or integral action on the heading
  only.
- ``"derived"``: our 13-state linearisation about `mjheli.trim()`, our weights (see
  `derived_weights`), K_dist from the model (0 at the true trim), integrators on u, v, w, psi
  only, and conditional integration as anti-windup.
- ``"governed"``: the derived design's gains, model and predictor with bounded errors: the
  regulator acts on the estimate clipped to `GOVERNED_FEEDBACK_LIMITS` and the integrators
  charge with the output clipped to `GOVERNED_INTEGRAL_LIMITS` (see `governed_design`). Inside
  the bounds it is the derived design; outside, each large error is answered as if it were at
  its bound, so the commands stay where the linear design holds.
- ``"scheduled"`` (`ScheduledDesign`): the derived design made at each trim of a grid of speeds
  and climbs (`SCHEDULE_SPEEDS`, `SCHEDULE_CLIMBS`), interpolated on the flight the position loop
  asks (`mjheli.flights.mission`); at hover, and without a path, it is the derived design.

Why the derived design integrates four outputs, not seven: with four inputs, at most four
integrators can be placed. The integrals of p, q, r duplicate phi, theta, psi (phi' = p), so
three combinations of z are invariant under any input: w'(Phi_z - I) = 0 and w' Gamma_z = 0.
They stay at eigenvalue 1 whatever the gain; DARE solvers (`discrete_lqr`) reject such a
system, and the report's 2000-step recursion lets S grow along them while L converges. `lq_gain`
solves this exactly: it splits z into a stabilisable part and the input-invariant combinations
(d and those three), solves `discrete_lqr` on the first and treats the second as constant
exogenous signals, which is the limit the report's recursion converges to.

A design is made once by one function per design (`DESIGNS`: `paper_design`, `derived_design`,
`governed_design`, `paper_simulink_design`, `paper_heading_design`, `scheduled_design`) and never
changes; `mjheli.control.controller.HoverController` runs one. To add a
design, write a function ``(params) -> ControllerDesign`` and register it in `DESIGNS`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import scipy.linalg

from mjheli.control.linear import DiscreteModel, LinearModel, discretise, linearise, paper_model, zero_order_hold
from mjheli.control.trim import trim
from mjheli.errors import InputError
from mjheli.physics.params import R50, Params
from mjheli.physics.state import MEASUREMENT_NAMES, STATE_NAMES

SAMPLE_TIME = 0.02  # s, the report's 20 ms

# R_ey = 0 in the report is singular; this regularisation (relative to the largest R_ex entry)
# moves the predictor gain by < 1e-6 relative (tests/test_controller.py).
MEASUREMENT_NOISE_FLOOR = 1e-12

# A reference manoeuvre the controller can be given besides its fed errors (`feedforward_matrix`):
# body accelerations [m/s^2] and the heading's rate [rad/s], asked of the derivatives of these
# states, then the rates of the four (jerk [m/s^3], heading acceleration [rad/s^2]).
REFERENCE_STATES = ("u", "v", "w", "psi")
REFERENCE_NAMES = ("a_x", "a_y", "a_z", "psi_dot", "j_x", "j_y", "j_z", "psi_ddot")


@dataclasses.dataclass(frozen=True)
class Weights:
    """LQ and Kalman weights of one design, diagonals in the order of the design's states."""

    Q1s: np.ndarray  # plant states
    Q1d: float  # disturbance state
    Q1i: np.ndarray  # integrators, in the order of `integrated`
    Q2: np.ndarray  # inputs u_lat, u_long, u_col, u_ped
    R_ex: np.ndarray  # process noise of the predictor, per plant state
    R_ey: np.ndarray  # measurement noise, per MEASUREMENT_NAMES
    integrated: tuple[str, ...]  # measured outputs with integral action


PAPER_WEIGHTS = Weights(  # (10.42), (10.47)-(10.49); states PAPER_STATES
    Q1s=np.array([1e6, 1e6, 1e6, 3270, 32.7, 100, 13210, 132.1, 1e4, 14.6, 14.6]),
    Q1d=0.0,
    Q1i=1e-3 * np.array([1e6, 1e6, 1e6, 3270, 32.7, 100, 1e4]),
    Q2=1e4 * np.array([32.7, 32.7e7, 32.7, 10]),
    R_ex=np.array([100, 100, 1, 1e4, 1e4, 1, 1, 1, 1, 1, 1.0]),
    R_ey=np.zeros(len(MEASUREMENT_NAMES)),
    integrated=MEASUREMENT_NAMES,
)


def _bryson(limits: dict[str, float], names: tuple[str, ...]) -> np.ndarray:
    """Bryson's rule: weight 1 / (acceptable deviation)^2 per entry."""
    return np.array([1.0 / limits[name] ** 2 for name in names])


# Derived weights by Bryson's rule, 1 / (acceptable deviation)^2. The scale is set by the
# recoveries of Table 11.5, not by the hover box: velocities 10 m/s (the cases start at up to
# 14 m/s, and 60 m/s down), roll and pitch 0.5 rad, yaw 0.5 rad, roll and pitch rates 0.2 rad/s,
# yaw rate 0.5 rad/s, inputs their Table 9.1 half-ranges. Tighter velocity weights (1-5 m/s
# were tried) make the regulator answer a 14 m/s offset with commands several times the
# cyclic's range; saturated for most of the flight, the linear design no longer holds and the
# aircraft tumbles in cases 1-5 and 7-9. With these weights the inputs saturate in under 10 %
# of the samples and every case recovers (scripts/figures.py, `mjheli scenarios`). The
# flybar states are left to their own damping. Predictor: the sensors are noise-free, so the
# measured states are trusted (R_ey small) and process noise on every state lets the
# predictor recover phi, theta and the flybar within a few samples.
DERIVED_STATE_DEVIATION = {
    "u": 10.0, "v": 10.0, "w": 10.0, "phi": 0.5, "theta": 0.5, "psi": 0.5,
    "p": 0.2, "q": 0.2, "r": 0.5,
    "beta_CR1s": 1.0, "beta_CR1c": 1.0, "beta_CR1s_dot": 100.0, "beta_CR1c_dot": 100.0,
    "beta_1s": 1.0, "beta_1c": 1.0, "r_fb": 1.0,  # rotor states of docs/model.md 15, where flown
}
DERIVED_INTEGRATED = ("u", "v", "w", "psi")
DERIVED_INTEGRAL_DEVIATION = {"u": 30.0, "v": 30.0, "w": 30.0, "psi": 1.0}  # sums of (10.28), m/s and rad
DERIVED_PROCESS_NOISE = {
    "u": 1.0, "v": 1.0, "w": 1.0, "phi": 1.0, "theta": 1.0, "psi": 1.0,
    "p": 1.0, "q": 1.0, "r": 1.0,
    "beta_CR1s": 1.0, "beta_CR1c": 1.0, "beta_CR1s_dot": 1.0, "beta_CR1c_dot": 1.0,
    "beta_1s": 1.0, "beta_1c": 1.0, "r_fb": 1.0,
}
DERIVED_MEASUREMENT_NOISE = 1e-4


def derived_weights(state_names: tuple[str, ...], params: Params = R50) -> Weights:
    """The derived design's weights for a model with `state_names`; the inputs' acceptable
    deviations are half their actuator ranges in `params` (R50: 0.175, 0.175, 0.0875 rad, 52 N)."""
    half_ranges = (params.input_limits[:, 1] - params.input_limits[:, 0]) / 2.0
    return Weights(
        Q1s=_bryson(DERIVED_STATE_DEVIATION, state_names),
        Q1d=0.0,
        Q1i=_bryson(DERIVED_INTEGRAL_DEVIATION, DERIVED_INTEGRATED),
        Q2=1.0 / half_ranges**2,
        R_ex=np.array([DERIVED_PROCESS_NOISE[name] for name in state_names]),
        R_ey=np.full(len(MEASUREMENT_NAMES), DERIVED_MEASUREMENT_NOISE),
        integrated=DERIVED_INTEGRATED,
    )


def augmented_system(plant: DiscreteModel, integrated: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(Phi_z, Gamma_z) of z = [x; d; x_i], the report's extmat_int_dist.m."""
    n = plant.Phi.shape[0]
    H_i = plant.H[[MEASUREMENT_NAMES.index(name) for name in integrated]]
    n_i = len(integrated)
    Phi_z = np.zeros((n + 1 + n_i, n + 1 + n_i))
    Phi_z[:n, :n] = plant.Phi
    Phi_z[:n, n] = plant.Gamma_d[:, 0]
    Phi_z[n, n] = 1.0
    Phi_z[n + 1 :, :n] = -H_i
    Phi_z[n + 1 :, n + 1 :] = np.eye(n_i)
    Gamma_z = np.vstack([plant.Gamma, np.zeros((1 + n_i, plant.Gamma.shape[1]))])
    return Phi_z, Gamma_z


def lq_gain(Phi: np.ndarray, Gamma: np.ndarray, Q1: np.ndarray, Q2: np.ndarray) -> np.ndarray:
    """Stationary discrete LQ gain L, u = -L z, for a system with input-invariant states.

    The combinations w'z with w'(Phi - I) = 0, w'Gamma = 0 (constant disturbances, redundant
    integrators) are constant whatever u does. With W an orthonormal basis of them and P of
    its complement, z = P'z_c + W zeta, and

        z_c(k+1) = A_c z_c + B_c u + E zeta,   A_c = P Phi P', B_c = P Gamma, E = P Phi W.

    `discrete_lqr` gives L_c, S_c for (A_c, B_c, P Q1 P', Q2). The constant zeta enters the
    optimal control as a feed-forward: with A_cl = A_c - B_c L_c and N = P Q1 W,

        L_zeta = (Q2 + B_c' S_c B_c)^-1 B_c' (I - A_cl')^-1 (S_c E + N),

    the fixed point of the Riccati recursion's cross term; L = L_c P + L_zeta W'.
    """
    size = Phi.shape[0]
    _, singular, vt = np.linalg.svd(np.hstack([Phi - np.eye(size), Gamma]).T)
    rank = int(np.sum(singular > 1e-9 * singular[0]))
    P, W = vt[:rank], vt[rank:].T  # left singular vectors of the transpose = rows of vt
    A_c, B_c, E = P @ Phi @ P.T, P @ Gamma, P @ Phi @ W
    Q_c = P @ Q1 @ P.T
    L_c, S_c = discrete_lqr(A_c, B_c, 0.5 * (Q_c + Q_c.T), Q2)  # symmetric up to round-off
    A_cl = A_c - B_c @ L_c
    G = np.linalg.solve(np.eye(rank) - A_cl.T, S_c @ E + P @ Q1 @ W)
    L_zeta = np.linalg.solve(Q2 + B_c.T @ S_c @ B_c, B_c.T @ G)
    return L_c @ P + L_zeta @ W.T


def discrete_lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(L, S): the stationary LQ gain u = -L x of x(k+1) = A x + B u and the Riccati solution S,
    S = Q + A'S(A - B L), L = (R + B'SB)^-1 B'SA (scipy's DARE solver, as python-control's dlqr)."""
    S = scipy.linalg.solve_discrete_are(A, B, Q, R)
    return np.linalg.solve(B.T @ S @ B + R, B.T @ S @ A), S


def known_input_matrix(model: LinearModel, dt: float, names: tuple[str, ...] = ("u", "v", "w")) -> np.ndarray:
    """ZOH input matrix (n, len(names)) of known inputs, one on the derivative of each named state
    (by default accelerations on u', v', w')."""
    B = np.zeros((len(model.state_names), len(names)))
    for column, name in enumerate(names):
        B[model.index(name), column] = 1.0
    return zero_order_hold(model.A, B, dt)[1]


def feedforward_matrix(model: LinearModel) -> np.ndarray:
    """(n + 4, 8): the state x_ref (first n rows) and input u_ref (last 4) per unit of each
    REFERENCE_NAMES entry, from the continuous model, with u, v, w and psi zero in x_ref (the
    fed velocity and heading errors carry them).

    Accelerations and heading rate (the first four): the steady state, A x + B u has u', v', w'
    equal to the asked body accelerations, psi' to the asked heading rate, every other
    derivative zero; n - 4 states and 4 inputs for n equations, one linear solve. Their rates
    (the last four): x_ref = X a + X' a' moves at X a' (the tilt's rate with a changing
    acceleration), which A X' + B U' = X provides, the same system again; the terms in a'' are
    left out (a jerk-limited reference has none between its steps of jerk)."""
    n = len(model.state_names)
    asked = [model.index(name) for name in REFERENCE_STATES]
    free = [i for i in range(n) if i not in asked]
    system = np.hstack([model.A[:, free], model.B])
    derivatives = np.zeros((n, len(REFERENCE_STATES)))
    derivatives[asked, range(len(REFERENCE_STATES))] = 1.0
    blocks = []
    for _ in range(2):  # the steady state, then its rate's
        try:
            solution = np.linalg.solve(system, derivatives)
        except np.linalg.LinAlgError:
            raise InputError("the design model has no steady accelerated flight: its linear model is singular there") from None
        x_ref = np.zeros((n, len(REFERENCE_STATES)))
        x_ref[free] = solution[: len(free)]
        blocks.append(np.vstack([x_ref, solution[len(free) :]]))
        derivatives = x_ref
    return np.hstack(blocks)


def predictor_gain(plant: DiscreteModel, R_ex: np.ndarray, R_ey: np.ndarray) -> np.ndarray:
    """One-step Kalman predictor gain K = Phi P H'(R_ey + H P H')^-1 (10.38)-(10.41): the LQ
    problem of the dual system (Phi', H'), as python-control's dlqe solves it.

    A singular R_ey (the report's 0) is lifted to MEASUREMENT_NOISE_FLOOR * max(R_ex).
    """
    floor = MEASUREMENT_NOISE_FLOOR * float(np.max(R_ex))
    dual_gain, _ = discrete_lqr(plant.Phi.T, plant.H.T, np.diag(R_ex), np.diag(np.maximum(R_ey, floor)))
    return dual_gain.T



class DesignArrays(NamedTuple):
    """A design as plain arrays and flags, what the compiled controller (`mjheli.control.controller`) takes."""

    Phi: np.ndarray  # (n, n)
    Gamma: np.ndarray  # (n, 4)
    Gamma_d: np.ndarray  # (n,) the disturbance's column
    H: np.ndarray  # (7, n)
    K: np.ndarray  # (n, 7) predictor gain
    L_x: np.ndarray  # (4, n)
    L_d: np.ndarray  # (4,)
    L_i: np.ndarray  # (4, n_i)
    K_dist: float
    operating_inputs: np.ndarray  # (4,)
    operating_outputs: np.ndarray  # (7,)
    integrated: np.ndarray  # (n_i,) int64 indices into MEASUREMENT_NAMES
    input_limits: np.ndarray  # (4, 2)
    anti_windup: bool
    starts_from_measurement: bool
    Gamma_coriolis: np.ndarray  # (n, 3), zeros where the design has none
    coriolis: bool
    estimate_offset: np.ndarray  # (n,)
    feedback_limits: np.ndarray  # (n, 2) lower and upper bound of each estimated state's deviation in u = -L z
    integral_limits: np.ndarray  # (n_i, 2) lower and upper bound of each integrated output's deviation in (10.28)
    Gamma_reference: np.ndarray  # (n, 4) ZOH input of the first four REFERENCE_NAMES on u', v', w', psi' (the fed errors' known input)
    reference_states: np.ndarray  # (n, 8) x_ref per unit of each REFERENCE_NAMES entry (`feedforward_matrix`)
    reference_inputs: np.ndarray  # (4, 8) u_ref likewise


@dataclasses.dataclass(frozen=True, eq=False)
class ControllerDesign:
    """Everything a hover controller needs, computed once: gains, models and the runtime choices.

    The runtime (`HoverController`) holds only the estimate and the integrators; every choice
    that distinguishes one design from another lives here as data.
    """

    name: str
    model: LinearModel  # continuous design model, deviations from its operating point
    plant: DiscreteModel  # its ZOH sample at SAMPLE_TIME
    weights: Weights
    L: np.ndarray  # LQ gain on z = [x; d; x_i], u = -L z
    K: np.ndarray  # one-step predictor gain
    anti_windup: bool  # conditional integration: integrators hold while an input saturates
    starts_from_measurement: bool  # first update sets the measured states of the estimate
    Gamma_coriolis: np.ndarray | None  # ZOH input of the velocity x rate products, or None
    input_limits: np.ndarray  # (4, 2) saturation, from the parameter file
    feedback_limits: np.ndarray  # (n, 2) the regulator acts on the estimate clipped to these (+-inf: as is)
    integral_limits: np.ndarray  # (n_i, 2) the integrators charge with the output clipped to these

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.model.state_names

    @property
    def integrated(self) -> list[int]:
        """Indices into MEASUREMENT_NAMES of the integrated outputs."""
        return [MEASUREMENT_NAMES.index(name) for name in self.weights.integrated]

    @property
    def operating_outputs(self) -> np.ndarray:
        state = self.model.operating_state
        return np.array([state[STATE_NAMES.index(name)] for name in MEASUREMENT_NAMES])

    @property
    def estimate_offset(self) -> np.ndarray:
        """The operating point of each estimated state (0 for states outside STATE_NAMES)."""
        state = self.model.operating_state
        return np.array([state[STATE_NAMES.index(n)] if n in STATE_NAMES else 0.0 for n in self.model.state_names])

    @functools.cached_property
    def feedforward(self) -> np.ndarray:
        """(n + 4, 8) x_ref and u_ref per unit of each REFERENCE_NAMES entry (`feedforward_matrix`)."""
        return feedforward_matrix(self.model)

    @functools.cached_property
    def arrays(self) -> DesignArrays:
        n = len(self.state_names)
        contiguous = np.ascontiguousarray
        return DesignArrays(
            Phi=contiguous(self.plant.Phi), Gamma=contiguous(self.plant.Gamma), Gamma_d=contiguous(self.plant.Gamma_d[:, 0]),
            H=contiguous(self.plant.H), K=contiguous(self.K), L_x=contiguous(self.L[:, :n]), L_d=contiguous(self.L[:, n]),
            L_i=contiguous(self.L[:, n + 1 :]), K_dist=float(self.model.K_dist),
            operating_inputs=contiguous(self.model.operating_inputs, dtype=float), operating_outputs=self.operating_outputs,
            integrated=np.array(self.integrated, dtype=np.int64), input_limits=contiguous(self.input_limits, dtype=float),
            anti_windup=self.anti_windup, starts_from_measurement=self.starts_from_measurement,
            Gamma_coriolis=np.zeros((n, 3)) if self.Gamma_coriolis is None else contiguous(self.Gamma_coriolis),
            coriolis=self.Gamma_coriolis is not None, estimate_offset=self.estimate_offset,
            feedback_limits=contiguous(self.feedback_limits, dtype=float),
            integral_limits=contiguous(self.integral_limits, dtype=float),
            Gamma_reference=contiguous(known_input_matrix(self.model, SAMPLE_TIME, REFERENCE_STATES)),
            reference_states=contiguous(self.feedforward[:n]), reference_inputs=contiguous(self.feedforward[n:]),
        )


Limits = dict[str, tuple[float, float]]  # state or output name -> (lower, upper) bound of its deviation
UNBOUNDED = (-np.inf, np.inf)


def bounds(limits: Limits, names) -> np.ndarray:
    """(len(names), 2) bounds of the named states or outputs; those missing from `limits` are unbounded."""
    return np.array([limits.get(name, UNBOUNDED) for name in names], dtype=float).reshape(len(names), 2)


def _design(name: str, model: LinearModel, weights: Weights, params: Params, *, anti_windup: bool,
            starts_from_measurement: bool, coriolis: bool) -> ControllerDesign:
    """The design `name`, its errors unbounded."""
    plant = discretise(model, SAMPLE_TIME)
    Phi_z, Gamma_z = augmented_system(plant, weights.integrated)
    Q1 = np.diag(np.concatenate([weights.Q1s, [weights.Q1d], weights.Q1i]))
    return ControllerDesign(
        name=name, model=model, plant=plant, weights=weights,
        L=lq_gain(Phi_z, Gamma_z, Q1, np.diag(weights.Q2)),
        K=predictor_gain(plant, weights.R_ex, weights.R_ey),
        anti_windup=anti_windup, starts_from_measurement=starts_from_measurement,
        Gamma_coriolis=known_input_matrix(model, SAMPLE_TIME) if coriolis else None,
        input_limits=np.array(params.input_limits),
        feedback_limits=bounds({}, model.state_names), integral_limits=bounds({}, weights.integrated),
    )


def paper_design(params: Params = R50) -> ControllerDesign:
    """The report's design: its published model, weights and K_dist; integrators on all seven
    outputs, no anti-windup, the estimate starting at the operating point. `params` gives only
    the actuator limits (the published model is fixed)."""
    return _design("paper", paper_model(), PAPER_WEIGHTS, params,
                   anti_windup=False, starts_from_measurement=False, coriolis=False)


def with_integral_gains(design: ControllerDesign, name: str, scale: dict[str, float]) -> ControllerDesign:
    """`design` renamed `name`, with the gain of each named integrator (an entry of its
    `weights.integrated`) multiplied by `scale[output]`, the others as they are: the same LQ and
    predictor gains, flown with integrators other than the ones they were designed for."""
    unknown = [output for output in scale if output not in design.weights.integrated]
    if unknown:
        raise InputError(f"design {design.name!r} has no integrator on {', '.join(unknown)}")
    n = len(design.state_names)
    L = design.L.copy()
    for output, factor in scale.items():
        L[:, n + 1 + design.weights.integrated.index(output)] *= factor
    return dataclasses.replace(design, name=name, L=L)


def paper_simulink_design(params: Params = R50) -> ControllerDesign:
    """The report's design with its integrators as a Simulink Discrete-Time Integrator runs them,
    x_i(k+1) = x_i(k) - T y(k) with T = SAMPLE_TIME, where the design scripts' (10.28) is a plain sum
    x_i(k+1) = x_i(k) - y(k): the integral gains L_i multiplied by T, every other gain the report's
    (docs/model.md 17)."""
    return with_integral_gains(paper_design(params), "paper-simulink", dict.fromkeys(MEASUREMENT_NAMES, SAMPLE_TIME))


def paper_heading_design(params: Params = R50) -> ControllerDesign:
    """The report's design with integral action on the heading only: the integral gains of u, v,
    w, p, q, r set to zero, the heading's and every other gain the report's (docs/model.md 17)."""
    others = [output for output in MEASUREMENT_NAMES if output != "psi"]
    return with_integral_gains(paper_design(params), "paper-heading", dict.fromkeys(others, 0.0))


def derived_design(params: Params = R50) -> ControllerDesign:
    """Our design: the linearisation of `params` about its trim (13 states for the report's model), `derived_weights`,
    integrators on u, v, w, psi with conditional integration, the estimate started from the first
    measurement (else u = 14 m/s looks like a 12 rad pitch to the predictor), and the velocity x
    rate products fed to the predictor as a known input."""
    model = linearise(params)
    return _design("derived", model, derived_weights(model.state_names, params), params,
                   anti_windup=True, starts_from_measurement=True, coriolis=True)


# Bounds of the governed design, deviations from trim (m/s, rad). Velocity: to brake, the derived
# gains tilt the disc by L_x[u_long, u] / L_x[u_long, theta], about 0.15 rad per m/s, so 14 m/s
# asks for a near-vertical pitch; 2.25 m/s asks for about 0.33 rad. Heading: the pedal saturates
# below 0.1 rad of heading error; beyond it the yaw rate builds up to several rad/s and couples
# into roll and pitch. Climb: the linear law answers w < 0 by cutting the collective to its
# stop; in its own upwash the rotor then loses its thrust and with it the cyclic's moment (and
# the inflow can have no solution), so the collective is cut for at most 0.25 m/s of climb and
# gravity brakes the rest, while the integrator charges with at most 0.5 m/s of it.
GOVERNED_FEEDBACK_LIMITS: Limits = {"u": (-2.25, 2.25), "v": (-2.25, 2.25), "w": (-0.25, np.inf), "psi": (-0.1, 0.1)}
GOVERNED_INTEGRAL_LIMITS: Limits = {"u": (-2.25, 2.25), "v": (-2.25, 2.25), "w": (-0.5, np.inf), "psi": (-0.1, 0.1)}


def governed_design(params: Params = R50) -> ControllerDesign:
    """The derived design with bounded errors, a saturating command governor: the regulator
    sees each velocity and heading error at most at its bound (`GOVERNED_FEEDBACK_LIMITS`), so
    a large offset is flown out at a bounded attitude, yaw rate and collective instead of the
    linear law's answer, which saturates the actuators and tumbles the helicopter; the
    integrators charge with the same bounded errors (`GOVERNED_INTEGRAL_LIMITS`), so that they
    do not wind up while the unsaturated commands fly a long recovery. Near hover, within the
    bounds, it is the derived design, and so shares its linear closed loop."""
    derived = derived_design(params)
    return dataclasses.replace(
        derived, name="governed",
        feedback_limits=bounds(GOVERNED_FEEDBACK_LIMITS, derived.state_names),
        integral_limits=bounds(GOVERNED_INTEGRAL_LIMITS, derived.weights.integrated),
    )


# The scheduled design's grid of steady flights (level and climbing at 2 m/s either way; trims of
# docs/model.md 19): 2.5 m/s apart in speed, where the derived hover design's pitch trim moves by
# at most 0.07 rad (models/r50-flight.toml, 17.5 to 20 m/s), a seventh of its accepted 0.5 rad
# (DERIVED_STATE_DEVIATION), so that the linear interpolation between two designs stays inside
# what each one holds; up to 20 m/s, a third beyond the 15 m/s the judged flights ask.
SCHEDULE_SPEEDS = (0.0, 2.5, 5.0, 7.5, 10.0, 12.5, 15.0, 17.5, 20.0)  # m/s, horizontal airspeed
SCHEDULE_CLIMBS = (-2.0, 0.0, 2.0)  # m/s, up


def _grid(values, what: str, unit: str) -> np.ndarray:
    """A schedule's axis: finite, strictly increasing and holding 0 (the hover point), or an InputError."""
    axis = np.array(values, dtype=float).ravel()
    if axis.size == 0 or not np.all(np.isfinite(axis)) or np.any(np.diff(axis) <= 0.0) or 0.0 not in axis:
        raise InputError(f"the schedule's {what} must be finite, strictly increasing and include 0 {unit}, got {values!r}")
    return axis


def _bracket(axis: np.ndarray, value: float) -> tuple[int, float]:
    """(i, w): `value` = (1 - w) axis[i] + w axis[i + 1], w in [0, 1); w = 0 at a grid point (the last: i = its index)."""
    i = int(np.searchsorted(axis, value, side="right")) - 1
    if i >= len(axis) - 1:
        return len(axis) - 1, 0.0
    return i, (value - axis[i]) / (axis[i + 1] - axis[i])


def _blend(a: DesignArrays, b: DesignArrays, w: float, varying: tuple[int, ...]) -> DesignArrays:
    """a + w (b - a) in the fields `varying` (the others, equal on the whole grid: flags, indices, limits, some
    infinite, as they are); a itself at w = 0."""
    if w == 0.0:
        return a
    fields = list(a)
    for k in varying:
        fields[k] = a[k] + w * (b[k] - a[k])
    return DesignArrays(*fields)


@dataclasses.dataclass(frozen=True, eq=False)
class ScheduledDesign(ControllerDesign):
    """LQ designs at a grid of steady flights, interpolated on the flight asked (`arrays_at`).

    Its own fields are the hover design's (the grid point at speed 0, climb 0, which is the
    derived design), so that without a path it flies as `derived` does; `grid[j][i]` is the
    design at SCHEDULE_CLIMBS[j], SCHEDULE_SPEEDS[i] (or the axes given), each made as `derived`
    is, linearised at that trim."""

    speeds: np.ndarray  # (n_V,) m/s
    climbs: np.ndarray  # (n_W,) m/s
    grid: tuple[tuple[ControllerDesign, ...], ...]  # [climb][speed]

    def arrays_at(self, speed: float, climb: float) -> DesignArrays:
        """The designs' arrays interpolated bilinearly at `speed` and `climb` [m/s] (gains, models,
        trim inputs and operating point alike), exactly a grid design's at its point; an
        InputError beyond the grid."""
        for value, axis, what in ((speed, self.speeds, "speed"), (climb, self.climbs, "climb")):
            if not axis[0] <= value <= axis[-1]:
                raise InputError(f"the scheduled design has no trim at {what} {value:g} m/s: its grid spans "
                                 f"{axis[0]:g} to {axis[-1]:g} m/s")
        i, along = _bracket(self.speeds, speed)
        j, up = _bracket(self.climbs, climb)
        rows = [_blend(self.grid[k][i].arrays, self.grid[k][min(i + 1, len(self.speeds) - 1)].arrays, along, self._varying)
                for k in (j, min(j + 1, len(self.climbs) - 1))]
        return _blend(*rows, up, self._varying)

    @functools.cached_property
    def _varying(self) -> tuple[int, ...]:
        """The DesignArrays fields that differ somewhere on the grid."""
        first = self.grid[0][0].arrays
        return tuple(k for k in range(len(first)) if any(not np.array_equal(first[k], d.arrays[k]) for row in self.grid for d in row))


def scheduled_design(params: Params = R50, speeds=SCHEDULE_SPEEDS, climbs=SCHEDULE_CLIMBS) -> ScheduledDesign:
    """The derived design made at each trim of the grid `speeds` x `climbs` [m/s] (straight and
    level or climbing, still air): linearised there, the derived weights, integrators and choices.
    The trims and linearisations come from the physics of `params`, never from stored figures, and
    are made once per params and grid in a process (`_scheduled`): 27 designs take about 4 s."""
    speed_axis, climb_axis = _grid(speeds, "speeds", "m/s"), _grid(climbs, "climbs", "m/s")
    if speed_axis[0] < 0.0:
        raise InputError(f"the schedule's speeds are airspeeds, at least 0 m/s, got {speeds!r}")
    return _scheduled(params, tuple(speed_axis), tuple(climb_axis))


@functools.lru_cache(maxsize=8)
def _scheduled(params: Params, speeds: tuple[float, ...], climbs: tuple[float, ...]) -> ScheduledDesign:
    def at(speed: float, climb: float) -> ControllerDesign:
        model = linearise(params, trim(params, speed=speed, climb=climb))
        return _design("derived", model, derived_weights(model.state_names, params), params,
                       anti_windup=True, starts_from_measurement=True, coriolis=True)

    grid = tuple(tuple(at(speed, climb) for speed in speeds) for climb in climbs)
    hover = grid[climbs.index(0.0)][speeds.index(0.0)]
    fields = {field.name: getattr(hover, field.name) for field in dataclasses.fields(ControllerDesign)}
    return ScheduledDesign(**(fields | {"name": "scheduled"}), speeds=np.array(speeds), climbs=np.array(climbs), grid=grid)


def with_noise(design: ControllerDesign, R_ex: np.ndarray, R_ey: np.ndarray) -> ControllerDesign:
    """`design` with its Kalman predictor redesigned for process-noise variances `R_ex` (one per
    design state) and measurement-noise variances `R_ey` (one per MEASUREMENT_NAMES), both per
    sample: real sensors in place of the design's own choice. The regulator, the bounds and
    everything else stay; a scheduled design's every grid design likewise."""
    weights = dataclasses.replace(design.weights, R_ex=np.array(R_ex, dtype=float), R_ey=np.array(R_ey, dtype=float))
    noisy = dataclasses.replace(design, weights=weights, K=predictor_gain(design.plant, weights.R_ex, weights.R_ey))
    if isinstance(design, ScheduledDesign):
        return dataclasses.replace(noisy, grid=tuple(tuple(with_noise(d, R_ex, R_ey) for d in row) for row in design.grid))
    return noisy


DESIGNS: dict[str, Callable[[Params], ControllerDesign]] = {
    "derived": derived_design, "paper": paper_design, "governed": governed_design,
    "paper-simulink": paper_simulink_design, "paper-heading": paper_heading_design, "scheduled": scheduled_design,
}
PAPER_VARIANTS = ("paper-simulink", "paper-heading")  # compared in their own table (docs/model.md 17)
# The README's other tables': without a path the scheduled design flies its hover point, the derived
# design, so it has its own table (scripts/envelope_flights.py).
BASE_DESIGNS = tuple(name for name in DESIGNS if name not in (*PAPER_VARIANTS, "scheduled"))



def make_design(name: str, params: Params = R50) -> ControllerDesign:
    """The registered design `name` for `params`."""
    try:
        return DESIGNS[name](params)
    except KeyError:
        raise InputError(f"design must be one of {', '.join(map(repr, DESIGNS))}, got {name!r}") from None
