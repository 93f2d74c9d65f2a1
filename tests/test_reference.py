"""The hand-written Newton-Euler reference model (MODEL.md section 3) and its open-loop
behaviour (MODEL.md section 11, last paragraph).

The rigid body is checked against NASA TM-2015-218675 atmospheric check-case 2 (the
tumbling brick, torque-free) and against the conservation laws of a torque-free body.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

import mjheli
from mjheli.errors import EulerSingularityError, NonFiniteError
from mjheli.physics import rotor
from mjheli.physics.frames import body_to_earth
from mjheli.physics.state import (
    BETA_CR1C,
    BETA_CR1S,
    INPUT_NAMES,
    N_STATES,
    PHI,
    PSI,
    STATE_NAMES,
    THETA,
    P,
    Q,
    R,
    U,
    V,
    W,
)

from nasa import read_rates as read_nasa_rates

# The brick in SI units, from the case's yaml (nasa_2015_scenario2_tumbling_brick_no_damping.yaml)
BRICK_YAML = dict(m=2.267961895, I_xx=0.002568217, I_yy=0.008421012, I_zz=0.009754656)
# ... and from the README's US units with exact conversion factors (1 slug = 14.5939029372 kg,
# 1 ft = 0.3048 m): the yaml rounds the inertia to 7 digits (relative ~3e-7), which alone
# moves the rates by ~6e-5 deg/s over 30 s.
SLUG, FT = 14.5939029372, 0.3048
BRICK_EXACT = dict(
    m=0.155404754 * SLUG,
    I_xx=0.001894220 * SLUG * FT**2,
    I_yy=0.006211019 * SLUG * FT**2,
    I_zz=0.007194665 * SLUG * FT**2,
)
BRICK_RATES_DEG = (10.0, 20.0, 30.0)  # body rates relative to inertial space, deg/s
NO_INPUT = (0.0, 0.0, 0.0, 0.0)
HOVER_INPUTS = (0.0, 0.0, 0.1026, 0.0)  # MODEL.md section 11: the report's operating point




def run_brick(brick: dict, rows: int, steps_per_row: int = 100):
    """Torque-free brick (rotor=False) at 1 ms: rates [deg/s] every 0.1 s, states, times."""
    model = mjheli.ReferenceModel(mjheli.R50.replace(**brick), timestep=0.001, rotor=False)
    state = np.zeros(N_STATES)
    state[P], state[Q], state[R] = np.radians(BRICK_RATES_DEG)
    model.reset(state)
    states, times = [model.state], [model.time]
    for _ in range(rows - 1):
        states.append(model.step(NO_INPUT, steps_per_row))
        times.append(model.time)
    states = np.array(states)
    return np.degrees(states[:, P : R + 1]), states, np.array(times), model


NASA_ROWS = 301  # 0 to 30 s every 0.1 s


@pytest.fixture(scope="module")
def brick_run():
    return run_brick(BRICK_YAML, NASA_ROWS)


def test_nasa_data_is_the_30_s_case():
    """The two files hold 301 rows at 0.1 s and start at 10, 20, 30 deg/s (inertial)."""
    for name, table in read_nasa_rates().items():
        assert table.shape == (NASA_ROWS, 4), name
        np.testing.assert_allclose(table[:, 0], np.arange(301) * 0.1, atol=1e-9)
        np.testing.assert_allclose(table[0, 1:], BRICK_RATES_DEG, atol=1e-9)


def test_nasa_tumbling_brick_body_rates(brick_run):
    """NASA TM-2015-218675 check-case 2 (yaml SI values): body rates of both simulations at
    every 0.1 s row over 30 s within 1e-3 deg/s (measured: 6.4e-5 deg/s, all of it from the
    yaml's 7-digit inertia; see the next test)."""
    rates, _, times, _ = brick_run
    for name, table in read_nasa_rates().items():
        np.testing.assert_allclose(times, table[:, 0], atol=1e-9)
        deviation = float(np.max(np.abs(rates - table[:, 1:])))
        assert deviation < 1e-3, f"{name}: largest body-rate deviation {deviation:.3g} deg/s"


@pytest.mark.agreement
def test_nasa_tumbling_brick_body_rates_with_exact_unit_conversion():
    """Check-case 2 with the README's US-unit inertia converted exactly: the rates match both
    simulations to 1e-8 deg/s (measured ~1e-10; the README quotes ~1e-9 for exact integration)."""
    tables = read_nasa_rates()
    rates, _, _, _ = run_brick(BRICK_EXACT, NASA_ROWS)
    for name, table in tables.items():
        deviation = float(np.max(np.abs(rates - table[:, 1:])))
        assert deviation < 1e-8, f"{name}: largest body-rate deviation {deviation:.3g} deg/s"


def test_torque_free_brick_conserves_energy_and_angular_momentum(brick_run):
    """Section 3, torque-free: rotational kinetic energy, |H| and the inertial vector
    H = R_sb I omega stay constant to 1e-8 relative over 30 s at 1 ms (RK4)."""
    _, states, times, model = brick_run
    assert times[-1] == pytest.approx(30.0, abs=1e-9)
    inertia = np.array([model.params.I_xx, model.params.I_yy, model.params.I_zz])

    def invariants(x):
        omega = x[P : R + 1]
        h_body = inertia * omega
        h_earth = np.array(body_to_earth(*x[PHI : PSI + 1])).reshape(3, 3) @ h_body
        return 0.5 * float(omega @ h_body), float(np.linalg.norm(h_body)), h_earth

    e0, h0, hv0 = invariants(states[0])
    for x in states[1:]:
        e, h, hv = invariants(x)
        assert abs(e / e0 - 1.0) < 1e-8
        assert abs(h / h0 - 1.0) < 1e-8
        assert np.linalg.norm(hv - hv0) / h0 < 1e-8


def test_free_fall_without_rotor():
    """Section 3 with gravity only (rotor=False): z'' = g, no rotation, exact for RK4."""
    model = mjheli.ReferenceModel(timestep=0.001, rotor=False)
    model.reset(np.zeros(N_STATES))
    state = model.step(NO_INPUT, 1000)
    assert state[W] == pytest.approx(9.81, rel=1e-12)
    assert state[2] == pytest.approx(0.5 * 9.81, rel=1e-9)
    np.testing.assert_allclose(state[[0, 1, U, V, PHI, THETA, PSI, P, Q, R]], 0.0, atol=1e-12)


# ------------------------------------------------------------------ errors and interface


@pytest.mark.parametrize("rotor_on", [True, False], ids=["rotor", "no_rotor"])
@pytest.mark.parametrize("offset", [0.0, 1e-7, -1e-7, 5e-8], ids=["exact", "+1e-7", "-1e-7", "+5e-8"])
@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["up", "down"])
def test_euler_singularity_is_reported(rotor_on, offset, sign):
    """Section 3: at |theta| = pi/2 (and within 1e-7 of it) derivatives() and step() raise
    EulerSingularityError with a message that says so."""
    model = mjheli.ReferenceModel(rotor=rotor_on)
    state = np.zeros(N_STATES)
    state[THETA] = sign * (math.pi / 2 + offset)
    with pytest.raises(EulerSingularityError, match="singular"):
        model.derivatives(state, HOVER_INPUTS)
    model.reset(state)
    with pytest.raises(EulerSingularityError, match="theta"):
        model.step(HOVER_INPUTS)
    np.testing.assert_array_equal(model.state, state)  # a failed step leaves the state alone


def test_near_but_not_at_singularity_is_fine():
    """Section 3: theta = pi/2 - 1e-3 is representable: finite derivatives."""
    state = np.zeros(N_STATES)
    state[THETA] = math.pi / 2 - 1e-3
    assert np.all(np.isfinite(mjheli.ReferenceModel().derivatives(state, HOVER_INPUTS)))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("index", [0, V, THETA, R, BETA_CR1C])
def test_non_finite_state_is_rejected_naming_the_entry(index, bad):
    """A NaN/inf state entry raises NonFiniteError naming it (reset and derivatives)."""
    state = np.zeros(N_STATES)
    state[index] = bad
    model = mjheli.ReferenceModel()
    with pytest.raises(NonFiniteError, match=rf"\b{STATE_NAMES[index]}="):
        model.reset(state)
    with pytest.raises(NonFiniteError, match=rf"\b{STATE_NAMES[index]}="):
        model.derivatives(state, HOVER_INPUTS)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
@pytest.mark.parametrize("index", range(4))
def test_non_finite_input_is_rejected_naming_the_entry(index, bad):
    """A NaN/inf input raises NonFiniteError naming it (step and derivatives)."""
    inputs = list(HOVER_INPUTS)
    inputs[index] = bad
    model = mjheli.ReferenceModel()
    model.reset(np.zeros(N_STATES))
    with pytest.raises(NonFiniteError, match=INPUT_NAMES[index]):
        model.step(inputs)
    with pytest.raises(NonFiniteError, match=INPUT_NAMES[index]):
        model.derivatives(np.zeros(N_STATES), inputs)
    assert model.time == 0.0


@pytest.mark.parametrize("length", [0, 12, 16, 20])
def test_wrong_length_state_raises_value_error(length):
    """The 19-entry state layout is enforced."""
    model = mjheli.ReferenceModel()
    with pytest.raises(ValueError, match="19"):
        model.reset(np.zeros(length))
    with pytest.raises(ValueError, match="19"):
        model.derivatives(np.zeros(length), HOVER_INPUTS)


@pytest.mark.parametrize("length", [3, 5])
def test_wrong_length_inputs_raise_value_error(length):
    """The 4-entry input layout is enforced."""
    model = mjheli.ReferenceModel()
    with pytest.raises(ValueError, match="4"):
        model.step(np.zeros(length))


def test_state_is_a_copy_and_time_advances():
    """DESIGN.md: state is a copy; reset sets time 0; step(n) advances time by n * timestep."""
    model = mjheli.ReferenceModel(timestep=0.002)
    start = np.zeros(N_STATES)
    start[V] = 1.0
    model.reset(start)
    start[V] = 99.0  # reset copied its argument
    assert model.state[V] == 1.0
    snapshot = model.state
    snapshot[:] = 7.0
    assert model.state[V] == 1.0 and model.state[U] == 0.0
    returned = model.step(HOVER_INPUTS, n=5)
    assert model.time == pytest.approx(5 * 0.002, abs=1e-15)
    np.testing.assert_array_equal(returned, model.state)
    returned[:] = 0.0
    assert model.state[V] != 0.0
    model.step(HOVER_INPUTS)
    assert model.time == pytest.approx(6 * 0.002, abs=1e-15)
    model.reset(np.zeros(N_STATES))
    assert model.time == 0.0


def test_step_n_equals_n_single_steps():
    """step(inputs, n) holds the inputs for n RK4 steps: the same as n calls of step(inputs)."""
    a, b = mjheli.ReferenceModel(), mjheli.ReferenceModel()
    start = np.zeros(N_STATES)
    start[U], start[PHI], start[Q] = 2.0, 0.1, 0.2
    a.reset(start)
    b.reset(start)
    a.step(HOVER_INPUTS, 20)
    for _ in range(20):
        b.step(HOVER_INPUTS)
    np.testing.assert_array_equal(a.state, b.state)
    assert a.time == pytest.approx(b.time, abs=1e-15)


def test_non_positive_timestep_rejected():
    """A timestep must be positive."""
    for dt in (0.0, -0.001):
        with pytest.raises(ValueError):
            mjheli.ReferenceModel(timestep=dt)


@pytest.mark.agreement
def test_derivatives_match_section_3_equations():
    """Section 3 (4.24)-(4.28): derivatives() equals the equations written out here, with the
    rotor wrench of evaluate_rotor, at an arbitrary state."""
    params = mjheli.R50
    x = np.array([1, -2, -3, 4.0, -1.5, 0.7, 0.2, -0.3, 1.1, 0.4, -0.25, 0.6, 0.01, -0.02, 0.3, -0.4, 0.0, 0.0, 0.0])
    inputs = (0.02, -0.01, 0.11, 3.0)
    d = mjheli.ReferenceModel(params).derivatives(x, inputs)
    u, v, w, phi, th, psi, p, q, r = x[U], x[V], x[W], x[PHI], x[THETA], x[PSI], x[P], x[Q], x[R]
    out = rotor.evaluate_rotor(
        params, u=u, v=v, w=w, p=p, q=q, r=r, beta_CR1s=x[BETA_CR1S], beta_CR1c=x[BETA_CR1C], beta_1s=0.0, beta_1c=0.0,
        r_fb=0.0, u_lat=inputs[0], u_long=inputs[1], u_col=inputs[2], u_ped=inputs[3],
    )
    (fx, fy, fz), (L, M, N) = out.force, out.torque
    mg = params.m * params.g
    fx, fy, fz = fx - mg * math.sin(th), fy + mg * math.sin(phi) * math.cos(th), fz + mg * math.cos(phi) * math.cos(th)
    m = params.m
    expected_body = [
        fx / m - q * w + r * v, fy / m + p * w - r * u, fz / m - p * v + q * u,
        p + math.sin(phi) * math.tan(th) * q + math.cos(phi) * math.tan(th) * r,
        math.cos(phi) * q - math.sin(phi) * r,
        (math.sin(phi) * q + math.cos(phi) * r) / math.cos(th),
        ((params.I_yy - params.I_zz) * q * r + L) / params.I_xx,
        ((params.I_zz - params.I_xx) * p * r + M) / params.I_yy,
        ((params.I_xx - params.I_yy) * p * q + N) / params.I_zz,
    ]
    np.testing.assert_allclose(d[U : R + 1], expected_body, rtol=1e-12, atol=1e-12)
    # position: R_sb = (Cx(phi) Cy(theta) Cz(psi))^T applied to (u, v, w), (4.4)-(4.8)
    cx = np.array([[1, 0, 0], [0, math.cos(phi), math.sin(phi)], [0, -math.sin(phi), math.cos(phi)]])
    cy = np.array([[math.cos(th), 0, -math.sin(th)], [0, 1, 0], [math.sin(th), 0, math.cos(th)]])
    cz = np.array([[math.cos(psi), math.sin(psi), 0], [-math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(d[:3], (cx @ cy @ cz).T @ np.array([u, v, w]), rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ open-loop checks (section 11)

DT = 0.001
CHAIN = ("v", "beta_1s", "p", "beta_1c", "q", "u")  # Figure 7.5's cause-and-effect order
CHAIN_SIGNS = {"v": -1, "beta_1s": +1, "p": +1, "beta_1c": -1, "q": -1, "u": +1}


def simulate(inputs, duration: float) -> np.ndarray:
    """Reference model from the operating point (state 0) with `inputs` held; every 1 ms."""
    model = mjheli.ReferenceModel(timestep=DT)
    model.reset(np.zeros(N_STATES))
    states = [model.state]
    for _ in range(round(duration / DT)):
        states.append(model.step(inputs))
    return np.array(states)


def main_rotor_flapping_along(states, inputs) -> tuple[np.ndarray, np.ndarray]:
    """beta_1s, beta_1c along a trajectory (algebraic, not states): evaluate_rotor at each sample."""
    b1s, b1c = [], []
    for x in states:
        out = rotor.evaluate_rotor(
            mjheli.R50, u=x[U], v=x[V], w=x[W], p=x[P], q=x[Q], r=x[R], beta_CR1s=x[BETA_CR1S], beta_CR1c=x[BETA_CR1C],
            beta_1s=0.0, beta_1c=0.0, r_fb=0.0, u_lat=inputs[0], u_long=inputs[1], u_col=inputs[2], u_ped=inputs[3],
        )
        b1s.append(out.main_rotor.beta_1s)
        b1c.append(out.main_rotor.beta_1c)
    return np.array(b1s), np.array(b1c)


@pytest.fixture(scope="module")
def unforced():
    """3 s from the operating point with no input change: the chain's signals."""
    states = simulate(HOVER_INPUTS, 3.0)
    b1s, b1c = main_rotor_flapping_along(states, HOVER_INPUTS)
    signals = {"v": states[:, V], "beta_1s": b1s, "p": states[:, P], "beta_1c": b1c, "q": states[:, Q], "u": states[:, U]}
    return np.arange(len(states)) * DT, signals, states


def first_response(t: np.ndarray, s: np.ndarray, fraction: float) -> tuple[float, int]:
    """When a signal first exceeds `fraction` of its peak magnitude over the window, and its sign."""
    above = np.flatnonzero(np.abs(s) > fraction * np.max(np.abs(s)))
    return float(t[above[0]]), int(np.sign(s[above[0]]))


def test_open_loop_only_v_moves_first():
    """Section 11 / Figure 7.5: at the operating point, v is the first mover.

    At t = 0 the tail-rotor force gives v' = T_TR/m ~ -0.0616 m/s^2 while p', q', u' are zero
    and the main rotor is untilted (beta_1s = beta_1c = 0): everything else in the chain
    follows from v. (w' is also non-zero, +3.6e-4 m/s^2: 0.1026 rad is 2.9e-6 rad below the
    collective for T = m g; w is not part of the chain.)"""
    d = mjheli.ReferenceModel().derivatives(np.zeros(N_STATES), HOVER_INPUTS)
    assert d[V] == pytest.approx(-0.0616, abs=1e-4)
    assert abs(d[U]) < 1e-15 and abs(d[P]) < 1e-15 and abs(d[Q]) < 1e-15
    b1s, b1c = main_rotor_flapping_along(np.zeros((1, N_STATES)), HOVER_INPUTS)
    assert b1s[0] == 0.0 and b1c[0] == 0.0
    # beta_1s is algebraic in v (dihedral + inflow terms of section 8): it starts with v
    dbeta_dv = -0.019016 * 0.1026 + 3275.879540 * 0.3064032692e-6 / math.pi**2 * 4.7616
    assert dbeta_dv < 0  # so v < 0 tilts the disc right, beta_1s > 0


@pytest.mark.parametrize("fraction", [0.001, 0.01, 0.05])
def test_open_loop_cause_and_effect_order(unforced, fraction):
    """Section 11 / Figure 7.5: with no input change, v negative first, then beta_1s positive,
    p positive, beta_1c negative, q negative, u positive.

    'Responds' = first exceeds `fraction` of its own peak magnitude over a 3 s window; the
    order must hold for 0.1 %, 1 % and 5 %. beta_1s has no dynamics of its own: it is
    proportional to v from the first instant and peaks early (0.5 s, the flybar and p then
    pull it back), so by this measure it crosses before v does; v's precedence is the
    derivative check of test_open_loop_only_v_moves_first. Here v must precede p and the rest."""
    t, signals, _ = unforced
    times, signs = {}, {}
    for name in CHAIN:
        times[name], signs[name] = first_response(t, signals[name], fraction)
    for name in CHAIN:
        assert signs[name] == CHAIN_SIGNS[name], f"{name} responds with sign {signs[name]}"
    order = ["beta_1s", "p", "beta_1c", "q", "u"]
    for first, then in itertools.pairwise(order):
        assert times[first] < times[then], f"{first} at {times[first]} s should precede {then} at {times[then]} s"
    assert times["v"] < times["p"]


def test_open_loop_signs_once_significant(unforced):
    """Section 11: once each chain signal exceeds 1 % of its peak, it keeps Figure 7.5's sign
    for the rest of the 3 s window."""
    _, signals, _ = unforced
    for name in CHAIN:
        s = signals[name]
        start = np.flatnonzero(np.abs(s) > 0.01 * np.max(np.abs(s)))[0]
        assert np.all(np.sign(s[start:]) == CHAIN_SIGNS[name]), name


def test_open_loop_pitch_rate_drag_transient(unforced):
    """What the run shows about q: for the first ~0.14 s q is slightly positive, because the
    drag torque's -Q sin(beta_1s) pitches the nose up (Q < 0, beta_1s > 0) before beta_1c
    has grown; then the thrust tilt -F_x h_m dominates and q goes negative (Figure 7.5's
    response). The positive excursion is under 1e-4 of the negative peak."""
    t, signals, _ = unforced
    q = signals["q"]
    positive = np.flatnonzero(q > 0)
    assert positive.size > 0 and t[positive[-1]] < 0.2
    assert q.max() < 1e-4 * abs(q.min())
    assert q[-1] < 0


@pytest.fixture(scope="module")
def unforced_short():
    return simulate(HOVER_INPUTS, 0.5)


STEP_CASES = [
    # (input index, step, {state: expected sign of the difference to the unstepped run})
    (0, 0.01, {P: +1, V: +1}),  # u_lat: p and v positive
    (1, 0.01, {Q: +1, U: -1}),  # u_long: q positive, u negative
    (2, 0.01, {W: -1, V: -1}),  # u_col: w negative (climb), v more negative (more drag, more tail force)
    (3, 1.0, {R: +1, V: -1}),  # u_ped [N]: r positive, v more negative
]
NAMES = {P: "p", Q: "q", R: "r", U: "u", V: "v", W: "w"}


@pytest.mark.parametrize("direction", [+1, -1], ids=["positive", "negative"])
@pytest.mark.parametrize("index,size,expected", STEP_CASES, ids=[INPUT_NAMES[c[0]] for c in STEP_CASES])
def test_open_loop_step_responses(unforced_short, index, size, expected, direction):
    """Section 11: steps of 0.01 rad (cyclic, collective) or 1 N (pedal) against the unstepped
    run: the listed states move with the listed sign at every sample of (0, 0.5] s; negative
    steps reverse them."""
    inputs = list(HOVER_INPUTS)
    inputs[index] += direction * size
    difference = simulate(inputs, 0.5) - unforced_short
    for state_index, sign in expected.items():
        d = difference[1:, state_index]
        assert np.all(np.sign(d) == direction * sign), (
            f"{INPUT_NAMES[index]} step {direction * size:+}: {NAMES[state_index]} difference "
            f"ranges {d.min():.3g}..{d.max():.3g}, expected sign {direction * sign:+d}"
        )
