"""The physics options of docs/model.md section 15 against closed forms, and models/r50-flight.toml
against the R-50 identified from flight data (the flight-validation issue's criteria)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mjheli
from mjheli.control.identified import STATES as IDENTIFIED_STATES
from mjheli.control.identified import compare, identified_model, rotor_fuselage_modes
from mjheli.control.linear import linear_states, linearise
from mjheli.control.trim import trim
from mjheli.errors import ParameterError
from mjheli.flights.scenario_table import run_scenarios
from mjheli.physics import rotor
from mjheli.physics.params import MODEL_DIR, R50, load_params
from mjheli.physics.state import EULER, N_STATES, RATES, ROTOR_STATES, STATE_NAMES, VELOCITY
from mjheli.plants.reference import ReferenceModel

FLIGHT = load_params(MODEL_DIR / "r50-flight.toml")
FIRST_ORDER = R50.replace(flapping="first-order", flap_rate_gain=None)  # the report's aircraft, section 15.1 only
BLADE_TAIL = dict(tail_rotor="blade-element", Omega_t=455.53, a_t=6.0, B_t=2.0, c_t=0.05, u_ped_min=-0.35, u_ped_max=0.35)


def rotor_at(params, state, inputs) -> rotor.RotorOutput:
    names = dict(zip(STATE_NAMES, state))
    return rotor.evaluate_rotor(
        params, **{n: names[n] for n in ("u", "v", "w", "p", "q", "r", "beta_CR1s", "beta_CR1c", "beta_1s", "beta_1c", "r_fb")},
        **dict(zip(("u_lat", "u_long", "u_col", "u_ped"), inputs)),
    )


# --- the parameter file's options ---------------------------------------------------------------


def test_the_report_model_runs_none_of_the_options():
    assert R50.option_codes == (0.0, 0.0, 0.0, 0.0)
    assert (R50.ground_effect_code, R50.signed_inflow_code, R50.power_torque_code) == (0.0, 0.0, 0.0)
    assert R50.flapping == "algebraic" and R50.tail_rotor == "ideal" and R50.K_beta == 0.0
    assert linear_states(R50) == STATE_NAMES[3:16]


def test_flight_file_loads_with_its_options():
    assert FLIGHT.flapping == "first-order" and FLIGHT.tail_rotor == "blade-element"
    assert FLIGHT.option_codes == (1.0, 1.0, 1.0, 0.0)
    assert FLIGHT.flap_rate_gain is None
    assert FLIGHT.rotor_torque == "power" and FLIGHT.A_Q is None and FLIGHT.B_Q is None
    assert linear_states(FLIGHT) == (*STATE_NAMES[3:16], "beta_1s", "beta_1c", "r_fb")


@pytest.mark.parametrize("changes, message", [
    (dict(flapping="quasi-steady"), "option 'flapping' must be one of"),
    (dict(flapping="first-order"), "'flap_rate_gain' belongs to the algebraic flapping"),
    (dict(flap_rate_gain=None), "'flap_rate_gain' is needed by flapping = 'algebraic'"),
    (dict(I_CR=0.01), "need all of a_CR, c_CR, I_CR"),
    (dict(tail_rotor="blade-element"), "needs field\\(s\\) Omega_t, a_t, B_t, c_t"),
    (dict(c_t=0.05), "need tail_rotor = 'blade-element'"),
    ({**BLADE_TAIL, "K_gyro": 0.2}, "needs its filter time constant 'T_gyro'"),
    ({**BLADE_TAIL, "B_t": 2.5}, "'B_t' is a number of blades"),
    (dict(K_beta=-1.0), "'K_beta' must not be negative"),
    (dict(S_fx=math.nan), "'S_fx' must be finite"),
])
def test_inconsistent_options_are_refused_by_name(changes, message):
    with pytest.raises(ParameterError, match=message):
        R50.replace(**changes)


def test_pedal_limits_are_in_rad_for_a_blade_element_tail_rotor(tmp_path):
    text = (MODEL_DIR / "r50-flight.toml").read_text()
    path = tmp_path / "newtons.toml"
    path.write_text(text.replace('u_ped_min = [-0.35, "rad"]', 'u_ped_min = [-52.0, "N"]'))
    with pytest.raises(ParameterError, match="'u_ped_min' must be given in 'rad', not 'N'"):
        load_params(path)
    path.write_text(text.replace('flapping = "first-order"', 'flaping = "first-order"'))
    with pytest.raises(ParameterError, match="unknown option 'flaping'"):
        load_params(path)


# --- 15.1 first-order flapping with physical signs ------------------------------------------


def test_steady_flapping_has_the_blade_element_rate_and_speed_terms():
    """Section 15.1 without spring: b_1s = A - (16/gamma) p/Omega + q/Omega - (8/3 theta_0 - 2 lambda) mu_v,
    b_1c = B - (16/gamma) q/Omega - p/Omega + (8/3 theta_0 - 2 lambda) mu_u (hover-order terms)."""
    p = FIRST_ORDER
    A, B, pr, qr, theta_0, v_i = 0.01, -0.02, 0.3, -0.2, 0.1, 4.8
    b_1s, b_1c = rotor.steady_flapping(p.vector, pr, qr, pr, qr, A, B, 0.0, 0.0, 0.0, v_i, theta_0)
    lock = 16.0 / p.gamma
    assert b_1s == pytest.approx(A - lock * pr / p.Omega + qr / p.Omega, rel=1e-13)
    assert b_1c == pytest.approx(B - lock * qr / p.Omega - pr / p.Omega, rel=1e-13)
    speed = 2.0  # m/s forward: the rotor flaps back, against the report's mrflap.m (section 8)
    mu, lam = speed / (p.Omega * p.R), v_i / (p.Omega * p.R)
    _, back = rotor.steady_flapping(p.vector, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, speed, 0.0, 0.0, v_i, theta_0)
    assert back == pytest.approx((8.0 / 3.0 * theta_0 - 2.0 * lam) * mu, rel=1e-13) and back > 0.0
    report_back = rotor.flapping(R50.vector, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, speed, 0.0, 0.0, v_i, theta_0)[1]
    assert report_back == pytest.approx(-back, rel=1e-13)


def test_hub_spring_couples_the_steady_flapping_as_the_multiblade_equations_say():
    """g beta_1s - k beta_1c = g b_1s and k beta_1s + g beta_1c = g b_1c, k = 2 K_beta / (B I_b Omega^2)."""
    p = FIRST_ORDER.replace(K_beta=300.0)
    free = rotor.steady_flapping(FIRST_ORDER.vector, 0.2, -0.1, 0.2, -0.1, 0.01, 0.02, 0.0, 0.0, 0.0, 4.8, 0.1)
    beta_1s, beta_1c = rotor.steady_flapping(p.vector, 0.2, -0.1, 0.2, -0.1, 0.01, 0.02, 0.0, 0.0, 0.0, 4.8, 0.1)
    g, k = p.gamma / 8.0, 2.0 * 300.0 / (p.B * p.I_b * p.Omega**2)
    assert p.hub_spring == pytest.approx(k, rel=1e-15)
    assert g * beta_1s - k * beta_1c == pytest.approx(g * free[0], rel=1e-12)
    assert k * beta_1s + g * beta_1c == pytest.approx(g * free[1], rel=1e-12)


def test_first_order_flapping_linearises_to_the_identified_structure():
    """Tf beta' = -beta - Tf (p or q) + ...: A[beta, beta] = -1/Tf, A[beta_1s, p] = A[beta_1c, q] = -1
    without a hub spring (with one, the spring's share of the rate terms: -(g^2 + g k gamma/16) /
    (g^2 + k^2)), the moment per flap angle (T h_m + K_beta) / I, and Tf = 16 / (gamma Omega)."""
    for params in (FIRST_ORDER, FLIGHT):
        model = linearise(params)
        A, i = model.A, model.index
        tf = 16.0 / (params.gamma * params.Omega)
        assert params.flapping_time_constant == pytest.approx(tf, rel=1e-15)
        g, k = params.gamma / 8.0, params.hub_spring
        on_axis = -(g * g + g * k * params.gamma / 16.0) / (g * g + k * k)
        for flap, rate in (("beta_1s", "p"), ("beta_1c", "q")):
            assert A[i(flap), i(flap)] == pytest.approx(-1.0 / tf, rel=1e-7)
            assert A[i(flap), i(rate)] == pytest.approx(on_axis, rel=1e-7)
        assert on_axis == -1.0 or params.K_beta > 0.0
    thrust = rotor_at(FLIGHT, trim(FLIGHT).state, trim(FLIGHT).inputs).main_rotor.T
    moment = thrust * FLIGHT.h_m + FLIGHT.K_beta
    assert A[i("p"), i("beta_1s")] == pytest.approx(moment / FLIGHT.I_xx, rel=1e-6)
    assert A[i("q"), i("beta_1c")] == pytest.approx(moment / FLIGHT.I_yy, rel=1e-6)


def test_first_order_flapping_relaxes_to_the_steady_flapping_of_the_solved_inflow():
    """beta' = (steady_flapping(v_i) - beta) / Tf at any state, with v_i the inflow solved for the
    tip-path plane that the states hold, and the thrust along that plane."""
    state = trim(FLIGHT).state.copy()
    state[VELOCITY], state[RATES] = (3.0, -1.0, 0.5), (0.2, -0.1, 0.3)
    state[[STATE_NAMES.index("beta_1s"), STATE_NAMES.index("beta_1c")]] = (0.02, -0.03)
    inputs = trim(FLIGHT).inputs + np.array([0.01, -0.005, 0.0, 0.0])
    out = rotor_at(FLIGHT, state, inputs)
    assert (out.main_rotor.beta_1s, out.main_rotor.beta_1c) == (0.02, -0.03)
    thrust, v_i = rotor.thrust_inflow(FLIGHT, u=3.0, v=-1.0, w=0.5, beta_1s=0.02, beta_1c=-0.03, theta_0=inputs[2])
    assert (out.main_rotor.T, out.main_rotor.v_i) == (thrust, v_i)
    steady = rotor.steady_flapping(FLIGHT.vector, 0.2, -0.1, 0.2, -0.1, out.A_MR, out.B_MR, 3.0, -1.0, 0.5, v_i, inputs[2])
    np.testing.assert_allclose(out.rates[:2], (np.array(steady) - (0.02, -0.03)) / FLIGHT.flapping_time_constant, rtol=1e-14)


# --- 15.3 the flybar's own Lock number ----------------------------------------------------------


def test_flybar_lock_number_from_its_own_paddles():
    p = FLIGHT
    expected = p.rho * p.a_CR * p.c_CR * (p.R_CR**4 - p.R_CR_P**4) / p.I_CR
    assert p.gamma_e == pytest.approx(expected, rel=1e-15)
    assert R50.gamma_e == pytest.approx(R50.gamma * (1.0 - (R50.R_CR_P / R50.R_CR) ** 4), rel=1e-15)


# --- 15.4 tail rotor and gyro -------------------------------------------------------------------


def test_tail_rotor_in_still_air_is_momentum_theory_and_symmetric():
    """T = k (2/3 Omega_t R_t theta - v_i) (6.1) and T = 2 rho A_t v_i^2 (6.2); the pitch reversed
    reverses the thrust."""
    p = FLIGHT
    for theta in (0.02, 0.1, 0.3):
        t_tr, v_i, converged = rotor.tail_rotor(p.vector, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, theta)
        thrust = -t_tr  # pushes towards -y_b
        assert converged and thrust > 0.0
        assert thrust == pytest.approx(p.tail_thrust_constant * (2.0 / 3.0 * p.Omega_t * p.R_t * theta - v_i), rel=1e-10)
        assert thrust == pytest.approx(2.0 * p.rho * math.pi * p.R_t**2 * v_i**2, rel=1e-10)
        mirrored = rotor.tail_rotor(p.vector, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -theta)
        assert mirrored[0] == pytest.approx(-t_tr, rel=1e-14) and mirrored[1] == pytest.approx(-v_i, rel=1e-14)


def test_tail_rotor_damps_yaw_and_sideslip():
    """A yaw rate r moves the tail hub by -l_t r along y_b: N_r = -l_t^2 dT/dw / I_zz < 0, and the
    sideslip derivative of the thrust is the same dT/dw."""
    p, theta, h = FLIGHT, 0.05, 1e-6
    dT_dw = (rotor.tail_rotor(p.vector, 0.0, h, 0.0, 0.0, 0.0, 0.0, theta)[0]
             - rotor.tail_rotor(p.vector, 0.0, -h, 0.0, 0.0, 0.0, 0.0, theta)[0]) / (2 * h)
    dT_dr = (rotor.tail_rotor(p.vector, 0.0, 0.0, 0.0, 0.0, 0.0, h, theta)[0]
             - rotor.tail_rotor(p.vector, 0.0, 0.0, 0.0, 0.0, 0.0, -h, theta)[0]) / (2 * h)
    assert dT_dw < 0.0  # sideways to the right: more push to the left
    assert dT_dr == pytest.approx(-p.l_t * dT_dw, rel=1e-6)


def test_gyro_filters_the_yaw_rate_into_the_tail_pitch():
    model = linearise(FLIGHT)
    A, B, i = model.A, model.B, model.index
    assert A[i("r_fb"), i("r")] == pytest.approx(FLIGHT.K_gyro / FLIGHT.T_gyro, rel=1e-7)
    assert A[i("r_fb"), i("r_fb")] == pytest.approx(-1.0 / FLIGHT.T_gyro, rel=1e-7)
    assert A[i("r"), i("r_fb")] == pytest.approx(-B[i("r"), 3], rel=1e-6)  # it acts on the pitch, u_ped - r_fb


def test_ideal_and_blade_element_tail_rotors_hold_the_same_hover():
    """Both cancel the main rotor's torque in the trim: the same roll angle, the blade-element one
    with the pitch whose thrust is Q / l_t."""
    bladed = R50.replace(flapping="first-order", flap_rate_gain=None, **BLADE_TAIL)
    ideal, hover = trim(R50), trim(bladed)
    assert hover.state[EULER][0] == pytest.approx(ideal.state[EULER][0], rel=1e-9)
    out = rotor_at(bladed, hover.state, hover.inputs)
    np.testing.assert_allclose(out.T_TR, out.Q / bladed.l_t, rtol=1e-9)
    assert 0.0 < hover.inputs[3] < bladed.u_ped_max


# --- 15.5 airframe ----------------------------------------------------------------------------


def test_airframe_forces_are_flat_plates_in_the_downwash():
    """Fuselage at the COG, fin and stabilizer at their points, each -rho/2 S (a |along| + |across|) across."""
    p = R50.replace(S_fx=0.5, S_fy=1.5, S_fz=0.8, S_vf=0.1, a_vf=2.5, l_vf=1.1, h_vf=0.2, S_hs=0.06, a_hs=3.5, l_hs=0.9, h_hs=0.05)
    u, v, w, pr, qr, r, v_i = 3.0, -1.0, 0.5, 0.2, -0.3, 0.4, 4.5
    f_x, f_y, f_z, L, M, N = rotor.airframe(p.vector, u, v, w, pr, qr, r, v_i)
    rho, w_air = p.rho, w - v_i
    speed = math.sqrt(u * u + v * v + w_air * w_air)
    v_fin, u_fin = v - 1.1 * r + 0.2 * pr, u - 0.2 * qr
    y_fin = -0.5 * rho * 0.1 * (2.5 * abs(u_fin) + abs(v_fin)) * v_fin
    w_stab, u_stab = w_air + 0.9 * qr, u - 0.05 * qr
    z_stab = -0.5 * rho * 0.06 * (3.5 * abs(u_stab) + abs(w_stab)) * w_stab
    expected = (-0.5 * rho * 0.5 * u * speed, -0.5 * rho * 1.5 * v * speed + y_fin, -0.5 * rho * 0.8 * w_air * speed + z_stab,
                0.2 * y_fin, 0.9 * z_stab, -1.1 * y_fin)  # r x F at (-l, 0, -h)
    np.testing.assert_allclose((f_x, f_y, f_z, L, M, N), expected, rtol=1e-14)
    hover_download = rotor.airframe(p.vector, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, v_i)[2]
    assert hover_download > 0.0  # the downwash pushes the fuselage down (+z_b)


def test_airframe_adds_to_the_rotor_wrench():
    p = R50.replace(S_fx=0.5)
    state, inputs = trim(R50).state.copy(), trim(R50).inputs
    state[VELOCITY] = (4.0, 0.0, 0.0)
    with_drag, without = rotor_at(p, state, inputs), rotor_at(R50, state, inputs)
    v_i = without.main_rotor.v_i
    drag = -0.5 * p.rho * 0.5 * 4.0 * math.sqrt(16.0 + v_i**2)
    assert with_drag.force[0] - without.force[0] == pytest.approx(drag, rel=1e-12)


# --- the flight file against the identified R-50 ---------------------------------------------


@pytest.fixture(scope="module")
def comparison():
    return {row.name: row for row in compare(FLIGHT)}


@pytest.mark.parametrize("name", ["Xu", "Yv", "Zw", "Lp", "Mq", "Nr"])
def test_every_damping_derivative_has_the_identified_sign(comparison, name):
    row = comparison[name]
    assert row.identified < 0.0 and row.mjheli < 0.0, row


@pytest.mark.parametrize("name", ["Tf", "Ts"])
def test_rotor_time_constants_within_20_percent(comparison, name):
    row = comparison[name]
    assert row.mjheli == pytest.approx(row.identified, rel=0.2), row


def test_the_report_model_fails_the_validation_it_was_never_built_for():
    """What the flight file fixes: no flapping lag, the wrong-signed Xu and pitch damping, no Nr."""
    rows = {row.name: row for row in compare(R50)}
    assert rows["Tf"].mjheli is None
    assert rows["Xu"].mjheli > 0.0 and rows["Mq"].mjheli > 0.0
    assert rows["Nr"].mjheli == pytest.approx(0.0, abs=1e-9)


def test_roll_and_pitch_rotor_fuselage_modes_match_the_identified_ones():
    """Within 25 % in natural frequency and 0.1 in damping ratio (measured: roll 11.89 rad/s, 0.160
    against 11.88, 0.224; pitch 8.41, 0.236 against 8.37, 0.203)."""
    identified = rotor_fuselage_modes(identified_model().A, IDENTIFIED_STATES)
    model = linearise(FLIGHT)
    ours = rotor_fuselage_modes(model.A, model.state_names)
    for axis in ("roll", "pitch"):
        assert ours[axis].frequency == pytest.approx(identified[axis].frequency, rel=0.25), (axis, ours, identified)
        assert abs(ours[axis].damping - identified[axis].damping) < 0.1, (axis, ours, identified)


@pytest.mark.agreement
@pytest.mark.parametrize("native", [True, False], ids=["native_callback", "python_callback"])
def test_both_plants_fly_the_flight_model_alike(native):
    """The cross-model tolerance of the report's model (tests/test_plant.py): 1e-11."""
    rng = np.random.default_rng(3)
    hover = trim(FLIGHT)
    plant, reference = mjheli.MujocoPlant(FLIGHT, native=native), ReferenceModel(FLIGHT)
    worst = 0.0
    for _ in range(5):
        state = hover.state.copy()
        state[VELOCITY] += rng.normal(0.0, 1.0, 3)
        state[EULER] += rng.normal(0.0, 0.05, 3)
        state[RATES] += rng.normal(0.0, 0.1, 3)
        state[ROTOR_STATES] += rng.normal(0.0, 0.01, N_STATES - ROTOR_STATES.start)
        inputs = hover.inputs + rng.normal(0.0, [0.01, 0.01, 0.005, 0.01])
        plant.reset(state)
        reference.reset(state)
        for _ in range(10):
            difference = np.abs(plant.step(inputs, 100) - reference.step(inputs, 100))
            worst = max(worst, difference[VELOCITY].max(), difference[EULER].max(), difference[RATES].max(),
                        difference[ROTOR_STATES].max())
    assert worst < 1e-11, worst


def test_the_derived_design_recovers_every_table_11_5_case_on_the_flight_model():
    """The derived design linearises and designs on r50-flight.toml; every case of Table 11.5
    reaches hover within the 30 s flight (on MuJoCo: the reference model cannot start case 5 at
    theta = pi/2)."""
    results = run_scenarios(plants=("mujoco",), designs=("derived",), params=FLIGHT)
    assert len(results) == 10
    slow = {r.case: r.time_to_hover_s for r in results if r.error or r.time_to_hover_s is None or r.time_to_hover_s > 30.0}
    assert not slow, slow
