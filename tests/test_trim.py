"""Hover trim (MODEL.md sections 4-11): inputs and attitude that hold the R-50 still."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mjheli
from mjheli.physics.state import PHI, POSITION, PSI, THETA, U_COL, U_LAT, U_LONG, U_PED

P = mjheli.R50


@pytest.fixture(scope="module")
def hover():
    return mjheli.trim()


def expected_roll(params: mjheli.Params) -> tuple[float, float]:
    """Roll and thrust of hover from the force balance alone (sections 3, 5, 6, 7).

    Zero roll and pitch torque, L = T sin(b1s) h_m + Q sin(b1c) = 0 and
    M = T sin(b1c) h_m - Q sin(b1s) = 0, admit only b1s = b1c = 0 (determinant
    T^2 h_m^2 + Q^2 > 0). Then the body y and z forces balance when
    T_TR + m g sin(phi) = 0 and T = m g cos(phi), i.e. tan(phi) = -T_TR / T, with
    T_TR = Q / l_t and Q = -(A_Q T^1.5 + B_Q). Solved here by fixed-point iteration."""
    mg = params.m * params.g
    phi = 0.0
    for _ in range(50):
        thrust = mg * math.cos(phi)
        t_tr = -(params.A_Q * thrust**1.5 + params.B_Q) / params.l_t
        phi = math.atan2(-t_tr, thrust)
    return phi, thrust


def test_trim_collective_is_the_reports(hover):
    """Section 11 operating point: u_col = 0.1026 rad (+-1e-4)."""
    assert abs(hover.inputs[U_COL] - 0.1026) <= 1e-4


def test_trim_roll_from_tail_force_and_weight(hover):
    """Section 12 item 10: trimmed hover rolls right by ~6.3 mrad, tan(phi) = -T_TR / T.

    The balance of expected_roll is exact, so the trim must match it to 1e-9 rad (the brief
    asked for 1e-5); and it must be the spec's 'about 6.3 mrad' to 0.05 mrad."""
    phi, _ = expected_roll(P)
    assert abs(hover.state[PHI] - phi) <= 1e-9
    assert abs(hover.state[PHI] - 6.3e-3) <= 5e-5


def test_trim_thrust_balances_weight(hover):
    """The trimmed thrust is m g cos(phi), from the collective via section 4's thrust model."""
    phi, thrust = expected_roll(P)
    T, _ = mjheli.physics.rotor.thrust_inflow(P, u=0, v=0, w=0, beta_1s=0, beta_1c=0, theta_0=hover.inputs[U_COL])
    assert pytest.approx(thrust, abs=1e-6) == T
    # T = m g needs 0.1026029 rad (section 4): the trim sits below it by m g (1 - cos phi) / 5645
    assert hover.inputs[U_COL] == pytest.approx(0.1026029 - P.m * P.g * (1 - math.cos(phi)) / 5645, abs=1e-7)


def test_trim_pedal_and_cyclic_are_zero(hover):
    """Ideal yaw gyro: u_ped = 0; untilted disc (b1s = b1c = 0) needs no cyclic, and no pitch."""
    assert abs(hover.inputs[U_PED]) <= 1e-10
    assert abs(hover.inputs[U_LAT]) <= 1e-10
    assert abs(hover.inputs[U_LONG]) <= 1e-10
    assert abs(hover.state[THETA]) <= 1e-10
    assert hover.state[PSI] == 0.0
    np.testing.assert_array_equal(hover.state[POSITION], 0.0)


def test_trim_residual(hover):
    """The trim's reported residual, and the model's own derivatives there, are < 1e-10."""
    assert hover.residual < 1e-10
    d = mjheli.ReferenceModel().derivatives(hover.state, hover.inputs)
    assert np.max(np.abs(d[3:])) < 1e-10


def test_trim_holds_for_one_second(hover):
    """Stepping the reference model from the trim for 1 s (1 ms RK4) moves the velocities,
    attitude, rates and flybar states by < 1e-8."""
    model = mjheli.ReferenceModel(timestep=0.001)
    model.reset(hover.state)
    final = model.step(hover.inputs, 1000)
    assert model.time == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(final[3:], hover.state[3:], rtol=0, atol=1e-8)
    np.testing.assert_allclose(final[POSITION], 0.0, atol=1e-8)
