"""Linear models of the hovering R-50: our numerical linearisation and the report's (8.64)-(8.67).

Two continuous models share one shape, `LinearModel`:

- `linearise()`: central differences of `ReferenceModel.derivatives` about a trim (hover by
  default, or any `mjheli.control.trim.trim` in the envelope, docs/model.md 19). The state
  is the reference model's without the earth-frame position (`linear_states`: 13 states for the
  report's model, `DERIVED_STATES`): nothing in the dynamics depends on x, y, z, the controller
  never sees them, and dropping them removes three uncontrollable integrators (the hover
  controller holds velocity, not place). The four control-rotor (flybar) states stay: in the
  report's model they are the rotor's only memory, since its main-rotor flapping is algebraic
  (docs/model.md 8); they give the 0.065 s lag that the report models as a first-order flapping
  state. The tip-path plane and the gyro's state join them where the parameter file flies them
  (section 15), and are left out where they are constant.
- `paper_model()`: the report's 11-state model, states `PAPER_STATES`, with every nonzero entry
  of (8.64)-(8.67) as docs/model.md section 11 lists them, errors included (section 12).

`flapping_held_jacobian()` maps our physics onto the report's state set for comparison: the
rigid-body rows with the main-rotor flapping (beta_1s, beta_1c) held as if it were a state,
which is what the report's columns for beta_1s, beta_1c mean.

`discretise()` samples a model with a zero-order hold (`zero_order_hold`, the matrix exponential
of the augmented system, as scipy.signal.cont2discrete and python-control's sample_system do).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg

from mjheli.control.trim import TrimResult, trim
from mjheli.errors import InputError
from mjheli.physics.helicopter import rotor_step
from mjheli.physics.params import R50, Params
from mjheli.physics.rigid_body import rigid_body_derivatives
from mjheli.physics.rotor import rotor_wrench, thrust_inflow
from mjheli.physics.state import (
    BETA_CR1C_DOT,
    INPUT_NAMES,
    MEASUREMENT_NAMES,
    RATES,
    ROTOR_STATES,
    STATE_NAMES,
    U_COL,
    U_PED,
    VELOCITY,
    R,
    U,
    V,
    Z,
    control_rotor_states,
    optional_states,
)
from mjheli.plants.reference import ReferenceModel

DERIVED_STATES = STATE_NAMES[Z + 1 : BETA_CR1C_DOT + 1]  # the report model's states less x, y, z
PAPER_STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "beta_1s", "beta_1c")  # (8.64)

# Central-difference steps, per unit: small enough that the O(h^2) truncation is far below the
# entries we test (halving them changes A and B by < 1e-7 relative, see tests/test_linear.py),
# large enough that the rotor solution's 1e-12 convergence tolerance stays out of the result.
STATE_STEP = 1e-5  # m/s, rad, rad/s
INPUT_STEP = {"u_lat": 1e-5, "u_long": 1e-5, "u_col": 1e-5, "u_ped": 1e-3}  # rad, rad, rad, N

# Report's operating point (docs/model.md 11): states 0, collective 0.1026 rad, other inputs 0.
PAPER_OPERATING_INPUTS = np.array([0.0, 0.0, 0.1026, 0.0])
PAPER_K_DIST = -0.1226  # m/s^2, the report's known disturbance on v' (10.9)-(10.11)
PAPER_FLAPPING_TAU = 0.078  # s, the report's flapping time constant (8.20)


@dataclasses.dataclass(frozen=True)
class LinearModel:
    """x' = A x + B u + B_d d, y = C x, in deviations from an operating point.

    `d` is the constant known disturbance on v' (10.9)-(10.11), of value `K_dist`.
    `operating_state` (N_STATES, reference layout) and `operating_inputs` (4) are the point the
    deviations are taken from.
    """

    A: np.ndarray
    B: np.ndarray
    B_d: np.ndarray  # (n, 1)
    C: np.ndarray  # (7, n): picks MEASUREMENT_NAMES
    state_names: tuple[str, ...]
    operating_state: np.ndarray
    operating_inputs: np.ndarray
    K_dist: float
    name: str

    def index(self, name: str) -> int:
        return self.state_names.index(name)



@dataclasses.dataclass(frozen=True)
class DiscreteModel:
    """x(k+1) = Phi x(k) + Gamma u(k) + Gamma_d d, y(k) = H x(k): the ZOH sample of a LinearModel."""

    Phi: np.ndarray
    Gamma: np.ndarray
    Gamma_d: np.ndarray  # (n, 1)
    H: np.ndarray
    dt: float
    model: LinearModel


def discretise(model: LinearModel, dt: float = 0.02) -> DiscreteModel:
    """Zero-order-hold sample of `model` at `dt` (the report's 20 ms)."""
    Phi, Gamma = zero_order_hold(model.A, np.hstack([model.B, model.B_d]), dt)
    n_inputs = len(INPUT_NAMES)
    return DiscreteModel(
        Phi=Phi, Gamma=Gamma[:, :n_inputs], Gamma_d=Gamma[:, n_inputs:], H=np.array(model.C, dtype=float), dt=dt, model=model,
    )


def zero_order_hold(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of x' = A x + B u held constant over dt: expm([[A, B], [0, 0]] dt)."""
    n, m = B.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = A, B
    sampled = scipy.linalg.expm(dt * augmented)[:n]
    return sampled[:, :n], sampled[:, n:]


def output_matrix(state_names: tuple[str, ...]) -> np.ndarray:
    """C picking the measured outputs MEASUREMENT_NAMES (u, v, w, p, q, r, psi) from a state."""
    C = np.zeros((len(MEASUREMENT_NAMES), len(state_names)))
    for row, name in enumerate(MEASUREMENT_NAMES):
        C[row, state_names.index(name)] = 1.0
    return C


def _disturbance_column(state_names: tuple[str, ...]) -> np.ndarray:
    B_d = np.zeros((len(state_names), 1))
    B_d[state_names.index("v"), 0] = 1.0  # the disturbance acts on v' (10.9)
    return B_d


def _operating_point(params: Params, trim_point: TrimResult | None) -> TrimResult:
    """`trim_point`, or the hover trim of `params` where it is None."""
    return trim(params) if trim_point is None else trim_point


def linear_states(params: Params) -> tuple[str, ...]:
    """The states a linearisation of `params` keeps: `DERIVED_STATES` (less the flybar's rates
    where it is first order), with the main rotor's tip-path plane under first-order flapping and
    the gyro's state where there is a gyro."""
    return STATE_NAMES[U : R + 1] + control_rotor_states(params) + optional_states(params)


def central_jacobian(f, x0: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """d f / d x at x0 by central differences, column j with step steps[j]."""
    columns = []
    for j, h in enumerate(steps):
        dx = np.zeros_like(x0)
        dx[j] = h
        columns.append((f(x0 + dx) - f(x0 - dx)) / (2.0 * h))
    return np.column_stack(columns)


def linearise(params: Params = R50, trim_point: TrimResult | None = None, *, step_scale: float = 1.0) -> LinearModel:
    """Continuous linear model of the reference model about a trim, states `linear_states`.

    `trim_point` is a `trim` of `params` anywhere in the envelope (flown in its wind); it defaults
    to the hover trim `mjheli.trim()` (phi = 6.3 mrad, the report's item 12.10).
    The derivative of those states is taken w.r.t. them and the 4 inputs by central
    differences with steps `STATE_STEP`, `INPUT_STEP` times `step_scale`; position is fixed at the
    operating point's (it does not enter the dynamics). `K_dist` is the model's own v' at the
    operating point: the constant the linear model misses there (0 at a true trim, -0.0616
    m/s^2 at the report's point). In a turn psi' is the turn rate there, and the deviations are
    taken from the turning trim (psi enters the dynamics only through a wind).
    """
    point = _operating_point(params, trim_point)
    state0, inputs0 = np.array(point.state, dtype=float), np.array(point.inputs, dtype=float)
    model = ReferenceModel(params)
    if any(point.wind):
        model.set_wind((*point.wind, 0.0, 0.0, 0.0))
    names = linear_states(params)
    reduced = [STATE_NAMES.index(name) for name in names]

    def f_state(x: np.ndarray) -> np.ndarray:
        full = state0.copy()
        full[reduced] = x
        return model.derivatives(full, inputs0)[reduced]

    def f_input(u: np.ndarray) -> np.ndarray:
        return model.derivatives(state0, u)[reduced]

    input_steps = np.array([INPUT_STEP[n] for n in INPUT_NAMES])
    if params.blade_element_tail_rotor:
        input_steps[U_PED] = INPUT_STEP["u_lat"]  # the pedal is a blade pitch [rad]
    A = central_jacobian(f_state, state0[reduced], np.full(len(names), STATE_STEP * step_scale))
    B = central_jacobian(f_input, inputs0, input_steps * step_scale)
    return LinearModel(
        A=A, B=B, B_d=_disturbance_column(names), C=output_matrix(names),
        state_names=names, operating_state=state0, operating_inputs=inputs0,
        K_dist=float(model.derivatives(state0, inputs0)[V]), name="derived",
    )


def paper_model() -> LinearModel:
    """The report's linear model (8.64)-(8.67), with its published numbers (docs/model.md 11).

    States `PAPER_STATES`, inputs (u_lat, u_long, u_col, u_ped), operating point collective
    0.1026 rad and every state 0; disturbance K_dist = -0.1226 m/s^2 on v'.
    """
    names = PAPER_STATES
    n = len(names)
    A = np.zeros((n, n))
    B = np.zeros((n, len(INPUT_NAMES)))

    def a(row: str, col: str, value: float) -> None:
        A[names.index(row), names.index(col)] = value

    def b(row: str, col: str, value: float) -> None:
        B[names.index(row), INPUT_NAMES.index(col)] = value

    a("u", "theta", -9.81), a("u", "beta_1c", -9.81)
    a("v", "phi", 9.81), a("v", "beta_1s", 9.81)
    a("p", "beta_1s", 260.7), a("p", "beta_1c", -4.453)
    a("q", "beta_1s", 1.427), a("q", "beta_1c", 83.54)
    a("phi", "p", 1.0), a("theta", "q", 1.0), a("psi", "r", 1.0)
    a("beta_1s", "beta_1s", -1.0 / PAPER_FLAPPING_TAU), a("beta_1c", "beta_1c", -1.0 / PAPER_FLAPPING_TAU)
    b("v", "u_col", -2.162), b("v", "u_ped", -0.02253), b("w", "u_col", -229.6)
    b("r", "u_ped", 0.2723), b("beta_1s", "u_lat", 1.0), b("beta_1c", "u_long", 1.0)
    operating_state = np.zeros(len(STATE_NAMES))
    return LinearModel(
        A=A, B=B, B_d=_disturbance_column(names), C=output_matrix(names), state_names=names,
        operating_state=operating_state, operating_inputs=PAPER_OPERATING_INPUTS.copy(),
        K_dist=PAPER_K_DIST, name="paper",
    )


def flapping_held_jacobian(params: Params = R50, trim_point: TrimResult | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Our physics in the report's state set: (A, B) rows for u..psi of `PAPER_STATES`.

    The report treats the main-rotor flapping as states; in our model it is algebraic. Holding
    beta_1s, beta_1c fixed (thrust and inflow re-solved with `thrust_inflow`, wrench from
    `rotor_wrench`, rigid body from (4.24)-(4.28)) gives the partial derivatives that the
    report's columns mean: e.g. A[p, beta_1s] = T h_m / I_xx. Returns A (9 x 11: rows u..psi,
    columns PAPER_STATES) and B (9 x 4); the flapping rows have no counterpart (the report's
    first-order flapping is compared by its step response instead). Defaults to the hover trim;
    a trim in the envelope must be in still air (the rotor functions take the state's velocity as the air's).
    """
    point = _operating_point(params, trim_point)
    if any(point.wind):
        raise InputError("flapping_held_jacobian takes a trim in still air: its rotor functions see the state's velocity as the air's")
    state0, inputs0 = np.array(point.state, dtype=float), np.array(point.inputs, dtype=float)
    body = (*state0[VELOCITY], *state0[RATES])
    flapping0 = rotor_step(params, body, state0[ROTOR_STATES], inputs0).rotor.main_rotor
    rigid = PAPER_STATES[:9]
    rigid_index = [STATE_NAMES.index(name) for name in rigid]

    def accelerations(z: np.ndarray) -> np.ndarray:
        """d/dt of the 9 rigid states at z = (11 paper states, u_col, u_ped) as deviations."""
        s = state0.copy()
        s[rigid_index] += z[:9]
        beta_1s, beta_1c = flapping0.beta_1s + z[9], flapping0.beta_1c + z[10]
        theta_0, u_ped = inputs0[U_COL] + z[11], inputs0[U_PED] + z[12]
        u, v, w = s[VELOCITY]
        T, v_i = thrust_inflow(params, u=u, v=v, w=w, beta_1s=beta_1s, beta_1c=beta_1c, theta_0=theta_0)
        force, torque = rotor_wrench(params, T=T, u_ped=u_ped, beta_1s=beta_1s, beta_1c=beta_1c, v_i=v_i, u=u, v=v, w=w)
        return np.array(rigid_body_derivatives(params, s[:12], force, torque))[rigid_index]

    steps = np.array([STATE_STEP] * 11 + [INPUT_STEP["u_col"], INPUT_STEP["u_ped"]])
    jacobian = central_jacobian(accelerations, np.zeros(13), steps)
    B = np.zeros((9, len(INPUT_NAMES)))
    B[:, U_COL], B[:, U_PED] = jacobian[:, 11], jacobian[:, 12]  # cyclic acts only through the flapping
    return jacobian[:, :11], B


def modes_across_speed(params: Params, speeds, *, climb: float = 0.0, turn_rate: float = 0.0) -> np.ndarray:
    """The eigenvalues of `linearise` at the trim of each of `speeds` [m/s] (`trim` with the climb
    and turn rate, in still air): an array (speeds, states), each row sorted slowest first
    (by size, then imaginary part). A speed that cannot trim raises its TrimError."""
    rows = []
    for speed in speeds:
        point = trim(params, speed=float(speed), climb=climb, turn_rate=turn_rate)
        rows.append(sorted(np.linalg.eigvals(linearise(params, point).A), key=lambda z: (abs(z), z.imag)))
    return np.array(rows)
