"""The first-order control rotor of docs/model.md section 10.1 (the report's Figure 7.4) against
its closed forms, against the second-order flybar it is cut from, and models/r50-first-order-flybar.toml."""

from __future__ import annotations

import numpy as np
import pytest

from mjheli.control.linear import DERIVED_STATES, linear_states, linearise
from mjheli.control.trim import trim
from mjheli.physics import rotor
from mjheli.physics.params import MODEL_DIR, R50, load_params
from mjheli.physics.state import BETA_CR1C_DOT, BETA_CR1S_DOT, STATE_NAMES
from mjheli.plants.reference import ReferenceModel

FIRST_ORDER_FLYBAR = R50.replace(control_rotor="first-order")
G = R50.gamma_e / 8.0  # g of section 10
OMEGA = R50.Omega


def rates(params, s, c, s_dot=0.0, c_dot=0.0, A_SP=0.0, B_SP=0.0, p=0.0, q=0.0, p_a=None, q_a=None, p_dot=0.0, q_dot=0.0):
    return rotor.control_rotor_derivatives(params, beta_CR1s=s, beta_CR1c=c, beta_CR1s_dot=s_dot, beta_CR1c_dot=c_dot,
                                           A_SP=A_SP, B_SP=B_SP, p=p, q=q, p_a=p_a, q_a=q_a, p_dot=p_dot, q_dot=q_dot)


def test_the_file_is_the_reports_model_with_the_first_order_flybar():
    assert R50.control_rotor == "second-order"
    assert load_params(MODEL_DIR / "r50-first-order-flybar.toml").fields() == FIRST_ORDER_FLYBAR.fields()


def test_its_poles_and_time_constant_are_the_closed_form():
    """Homogeneous, (c', s') = Omega / (4 + g^2) [[-2g, -g^2], [g^2, -2g]] (c, s): poles
    Omega (-2 g +- i g^2) / (4 + g^2), time constant (4 + g^2) / (2 g Omega) = 0.06658 s."""
    columns = []
    for s, c in ((1.0, 0.0), (0.0, 1.0)):  # linear in the states: the columns of the Jacobian
        s_rate, c_rate, s_acc, c_acc = rates(FIRST_ORDER_FLYBAR, s, c)
        assert s_acc == c_acc == 0.0  # the rates are not flown
        columns.append([s_rate, c_rate])
    jacobian = np.array(columns).T  # d(s', c') / d(s, c)
    expected = OMEGA / (4.0 + G**2) * np.array([[-2.0 * G, G**2], [-(G**2), -2.0 * G]])
    np.testing.assert_allclose(jacobian, expected, rtol=1e-12, atol=1e-9)
    poles = np.sort_complex(np.linalg.eigvals(jacobian))
    closed_form = OMEGA * (-2.0 * G + np.array([-1j, 1j]) * G**2) / (4.0 + G**2)
    np.testing.assert_allclose(poles, closed_form, rtol=1e-12)
    assert -1.0 / poles.real.max() == pytest.approx((4.0 + G**2) / (2.0 * G * OMEGA), rel=1e-12)
    assert -1.0 / poles.real.max() == pytest.approx(0.06658, abs=5e-6)


def test_it_is_the_second_order_flybar_with_its_flap_accelerations_dropped():
    """Fed its own rates as the rate states, the second-order flybar's c'' and s'' vanish: the
    first-order balances are the second-order ones without those two terms, and nothing else."""
    rng = np.random.default_rng(21)
    for _ in range(100):
        s, c, A_SP, B_SP = rng.uniform(-0.1, 0.1, 4)
        p, q, p_a, q_a, p_dot, q_dot = rng.uniform(-2.0, 2.0, 6)
        forcing = dict(A_SP=A_SP, B_SP=B_SP, p=p, q=q, p_a=p_a, q_a=q_a, p_dot=p_dot, q_dot=q_dot)
        s_rate, c_rate, _, _ = rates(FIRST_ORDER_FLYBAR, s, c, **forcing)
        _, _, s_acc, c_acc = rates(R50, s, c, s_rate, c_rate, **forcing)
        scale = G * OMEGA**2 * max(abs(s), abs(c), abs(A_SP), abs(B_SP))
        assert abs(s_acc) <= 1e-12 * scale and abs(c_acc) <= 1e-12 * scale


def test_its_steady_state_is_the_second_order_flybars():
    """Section 10's steady state: beta_CR1s = A_SP - (16/gamma_e) p/Omega + q_a/Omega and
    beta_CR1c = -B_SP + (16/gamma_e) q/Omega + p_a/Omega, so the mixer's unit gain holds."""
    A_SP, B_SP, p, q, p_a, q_a = 0.05, -0.03, 0.4, -0.7, 0.1, 0.2
    s = A_SP - 16.0 / R50.gamma_e * p / OMEGA + q_a / OMEGA
    c = -B_SP + 16.0 / R50.gamma_e * q / OMEGA + p_a / OMEGA
    s_rate, c_rate, _, _ = rates(FIRST_ORDER_FLYBAR, s, c, A_SP=A_SP, B_SP=B_SP, p=p, q=q, p_a=p_a, q_a=q_a)
    assert abs(s_rate) < 1e-12 and abs(c_rate) < 1e-12


def test_the_aircraft_trims_as_the_reports_and_linearises_without_the_flybar_rates():
    np.testing.assert_allclose(trim(FIRST_ORDER_FLYBAR).inputs, trim(R50).inputs, rtol=0, atol=1e-14)
    names = linear_states(FIRST_ORDER_FLYBAR)
    assert names == tuple(n for n in DERIVED_STATES if n not in ("beta_CR1s_dot", "beta_CR1c_dot"))
    model = linearise(FIRST_ORDER_FLYBAR)
    bar = [model.index("beta_CR1s"), model.index("beta_CR1c")]
    held = linearise(R50)  # the second-order flybar's slow pair has the same real part to 3 %
    slow = np.linalg.eigvals(model.A[np.ix_(bar, bar)]).real.max()
    held_bar = [held.index(n) for n in ("beta_CR1s", "beta_CR1c", "beta_CR1s_dot", "beta_CR1c_dot")]
    assert slow == pytest.approx(np.linalg.eigvals(held.A[np.ix_(held_bar, held_bar)]).real.max(), rel=0.03)


def test_a_flight_holds_the_rate_states():
    plant = ReferenceModel(FIRST_ORDER_FLYBAR)
    start = trim(FIRST_ORDER_FLYBAR).state
    start[STATE_NAMES.index("phi")] += 0.2
    plant.reset(start)
    for _ in range(500):
        plant.step(trim(FIRST_ORDER_FLYBAR).inputs)
    assert plant.state[BETA_CR1S_DOT] == plant.state[BETA_CR1C_DOT] == 0.0
    assert abs(plant.state[STATE_NAMES.index("beta_CR1s")]) > 1e-4  # the flybar flew
