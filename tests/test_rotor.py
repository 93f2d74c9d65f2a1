"""The rotor sub-models, MODEL.md sections 4-10, against the spec's equations and numbers.

Tolerances on printed reference numbers are half a unit in the last printed digit unless
a comment says otherwise; equation checks are re-evaluated here from MODEL.md's formulas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import mjheli
from mjheli.physics import rotor

pytestmark = pytest.mark.agreement  # equation checks: run compiled and with NUMBA_DISABLE_JIT=1

P = mjheli.R50
MG = P.m * P.g  # 435.407 N
HOVER = dict(u=0.0, v=0.0, w=0.0, beta_1s=0.0, beta_1c=0.0)


def thrust(theta_0: float, **motion) -> float:
    args = dict(HOVER, **motion)
    return rotor.thrust_inflow(P, theta_0=theta_0, **args)[0]


# ------------------------------------------------------------------ section 4: thrust and inflow


def test_hover_thrust_and_inflow_at_report_collective():
    """Section 4: theta_0 = 0.1026 rad, no motion or flapping: T = 435.391 N, v_i = 4.7616 m/s."""
    T, v_i = rotor.thrust_inflow(P, theta_0=0.1026, **HOVER)
    assert abs(T - 435.391) <= 5e-4
    assert abs(v_i - 4.7616) <= 5e-5


def test_collective_for_weight():
    """Section 4: theta_0 = 0.1026029 rad gives T = m g.

    Tolerance: theta_0 is printed to 1e-7 rad, i.e. +-5e-8 rad, times dT/dtheta_0 = 5645 N/rad
    gives +-2.8e-4 N; 3e-4 N is used."""
    assert abs(thrust(0.1026029) - MG) <= 3e-4


def test_thrust_slope_at_hover():
    """Section 4: dT/dtheta_0 at T = m g is 5645 N/rad (central difference, h = 1e-6 rad)."""
    h = 1e-6
    slope = (thrust(0.1026029 + h) - thrust(0.1026029 - h)) / (2 * h)
    assert abs(slope - 5645.0) <= 0.5


def test_thrust_at_full_collective():
    """Section 4 and section 12 item 6: theta_0 = 0.175 rad gives 868.5 N (not the report's 1823 N)."""
    assert abs(thrust(0.175) - 868.5) <= 0.05


def inflow_residuals(T, v_i, *, u, v, w, beta_1s, beta_1c, theta_0):
    """Residuals of (6.1)-(6.7) as MODEL.md section 4 writes them, evaluated independently."""
    w_r = w + (beta_1c + P.i_s) * u - beta_1s * v
    w_b = w_r + (2.0 / 3.0) * P.Omega * P.R * theta_0
    T_eq = (w_b - v_i) * P.rho * P.Omega * P.R**2 * P.a * P.B * P.c / 4.0
    vhat2 = u**2 + v**2 + w_r * (w_r - 2.0 * v_i)
    A = math.pi * P.R**2
    v_i2 = math.sqrt((vhat2 / 2.0) ** 2 + (T / (2.0 * P.rho * A)) ** 2) - vhat2 / 2.0
    return T - T_eq, v_i**2 - v_i2


CONDITIONS = [
    dict(u=0.0, v=0.0, w=0.0, beta_1s=0.0, beta_1c=0.0, theta_0=0.1026),
    dict(u=0.0, v=0.0, w=0.0, beta_1s=0.0, beta_1c=0.0, theta_0=0.175),
    dict(u=10.0, v=0.0, w=0.0, beta_1s=0.0, beta_1c=0.02, theta_0=0.1026),
    dict(u=-3.0, v=5.0, w=1.0, beta_1s=-0.03, beta_1c=0.01, theta_0=0.12),
    dict(u=0.0, v=0.0, w=-3.0, beta_1s=0.0, beta_1c=0.0, theta_0=0.15),  # climb
    dict(u=0.0, v=0.0, w=2.0, beta_1s=0.0, beta_1c=0.0, theta_0=0.08),  # gentle descent
    dict(u=15.0, v=-15.0, w=10.0, beta_1s=0.05, beta_1c=-0.05, theta_0=0.05),
]


@pytest.mark.parametrize("condition", CONDITIONS, ids=range(len(CONDITIONS)))
def test_thrust_inflow_satisfies_equations_6_1_to_6_7(condition):
    """Section 4: the returned (T, v_i) satisfy (6.1)-(6.7) to ~1e-10 (residual check), v_i >= 0."""
    T, v_i = rotor.thrust_inflow(P, **condition)
    r_thrust, r_inflow = inflow_residuals(T, v_i, **condition)
    assert v_i >= 0.0
    assert abs(r_thrust) <= 1e-10 * max(1.0, abs(T))
    assert abs(r_inflow) <= 1e-10 * max(1.0, v_i**2)


# ------------------------------------------------------------------ sections 5-7: drag, tail, wrench


def test_drag_torque_at_hover():
    """Section 5: Q = -(A_Q |T|^1.5 + B_Q) = -3.2807 N m in hover.

    'Hover' here is T = m g (section 4): at the rounder T = 435.391 N of theta_0 = 0.1026 the
    formula gives -3.28056, which would print -3.2806."""
    assert abs(rotor.main_rotor_drag(P, MG) - (-3.2807)) <= 5e-5
    assert rotor.main_rotor_drag(P, 300.0) == pytest.approx(-(3.6e-4 * 300.0**1.5 + 0.01), rel=1e-14)
    assert rotor.main_rotor_drag(P, -300.0) == rotor.main_rotor_drag(P, 300.0)  # |T|


def test_tail_rotor_force_and_lateral_acceleration_at_hover():
    """Section 6: hover (T = m g, no flapping, no pedal) T_TR = -2.7339 N, T_TR/m = -0.06160 m/s^2."""
    t_tr = rotor.tail_rotor_thrust(P, T=MG, beta_1s=0.0, beta_1c=0.0, u_ped=0.0)
    assert abs(t_tr - (-2.7339)) <= 5e-5
    assert abs(t_tr / P.m - (-0.06160)) <= 5e-6


def test_pedal_sign_is_the_codes():
    """Section 6: T_TR = ... - u_ped (the report's code sign, not its text's + u_ped)."""
    t0 = rotor.tail_rotor_thrust(P, T=MG, beta_1s=0.0, beta_1c=0.0, u_ped=0.0)
    t1 = rotor.tail_rotor_thrust(P, T=MG, beta_1s=0.0, beta_1c=0.0, u_ped=2.5)
    assert t1 - t0 == pytest.approx(-2.5, abs=1e-12)


WRENCH_CASES = [
    dict(T=MG, u_ped=0.0, beta_1s=0.0, beta_1c=0.0),
    dict(T=500.0, u_ped=3.0, beta_1s=0.04, beta_1c=-0.03),
    dict(T=200.0, u_ped=-52.0, beta_1s=-0.1, beta_1c=0.08),
    dict(T=868.5, u_ped=52.0, beta_1s=0.2, beta_1c=0.15),
]
OFFSET_PARAMS = [P, P.replace(l_m=0.05, y_m=-0.03, h_t=0.15, h_m=0.25, l_t=1.1)]


@pytest.mark.parametrize("params", OFFSET_PARAMS, ids=["R50", "offset_hubs"])
@pytest.mark.parametrize("case", WRENCH_CASES, ids=range(len(WRENCH_CASES)))
def test_yaw_torque_is_pedal_times_tail_arm(params, case):
    """Sections 6-7: the ideal yaw gyro leaves N = u_ped l_t, whatever the thrust and flapping.

    With offset hubs too: the tail rotor cancels the whole main-rotor yaw torque
    l_m F_y - y_m F_x + Q cos b1s cos b1c (the z component of r_MR x F_MR plus the drag)."""
    _, torque = rotor.rotor_wrench(params, **case)
    assert torque[2] == pytest.approx(case["u_ped"] * params.l_t, abs=1e-12)


@pytest.mark.parametrize("params", OFFSET_PARAMS, ids=["R50", "offset_hubs"])
@pytest.mark.parametrize("case", WRENCH_CASES, ids=range(len(WRENCH_CASES)))
def test_rotor_wrench_against_numpy_cross_products(params, case):
    """Section 7: force = F_MR + F_TR, torque = r_MR x F_MR + r_TR x F_TR + drag torque (5.28)."""
    T, b1s, b1c, u_ped = case["T"], case["beta_1s"], case["beta_1c"], case["u_ped"]
    F_MR = np.array([-T * math.sin(b1c), T * math.sin(b1s), -T * math.cos(b1s) * math.cos(b1c)])
    Q = -(params.A_Q * abs(T) ** 1.5 + params.B_Q)
    drag = np.array([Q * math.sin(b1c), -Q * math.sin(b1s), Q * math.cos(b1s) * math.cos(b1c)])
    r_MR = np.array([params.l_m, params.y_m, -params.h_m])
    r_TR = np.array([-params.l_t, 0.0, -params.h_t])
    # the tail rotor cancels the main rotor's yaw torque, then adds -u_ped (section 6)
    T_TR = (np.cross(r_MR, F_MR)[2] + drag[2]) / params.l_t - u_ped
    F_TR = np.array([0.0, T_TR, 0.0])
    force, torque = rotor.rotor_wrench(params, **case)
    np.testing.assert_allclose(force, F_MR + F_TR, rtol=0, atol=1e-12 * max(1.0, T))
    np.testing.assert_allclose(torque, np.cross(r_MR, F_MR) + np.cross(r_TR, F_TR) + drag, rtol=0, atol=1e-11)


def test_rotor_wrench_r50_closed_form():
    """Section 7: with l_m = y_m = h_t = 0, L = F_y h_m + Q sin b1c, M = -F_x h_m - Q sin b1s."""
    T, b1s, b1c = 450.0, 0.03, -0.02
    _, torque = rotor.rotor_wrench(P, T=T, u_ped=1.0, beta_1s=b1s, beta_1c=b1c)
    Q = rotor.main_rotor_drag(P, T)
    assert torque[0] == pytest.approx(T * math.sin(b1s) * 0.2 + Q * math.sin(b1c), abs=1e-12)
    assert torque[1] == pytest.approx(T * math.sin(b1c) * 0.2 - Q * math.sin(b1s), abs=1e-12)


# ------------------------------------------------------------------ section 8: main-rotor flapping

FLAP_BASE = dict(p=0.0, q=0.0, A_MR=0.0, B_MR=0.0, u=0.0, v=0.0, w=0.0, v_i=4.7616, theta_0=0.1026)


def flap(**changes) -> np.ndarray:
    return np.array(rotor.main_rotor_flapping(P, **dict(FLAP_BASE, **changes)))


def partial(name: str, h: float = 1e-6, **at) -> np.ndarray:
    return (flap(**{**at, name: at.get(name, 0.0) + h}) - flap(**{**at, name: at.get(name, 0.0) - h})) / (2 * h)


def test_flapping_unit_gain_from_mixed_cyclic():
    """Section 8: unit gain A_MR -> beta_1s and B_MR -> beta_1c, no cross-coupling in hover."""
    np.testing.assert_allclose(partial("A_MR"), [1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(partial("B_MR"), [0.0, 1.0], atol=1e-6)


def test_flapping_rate_terms():
    """Section 8: -0.068309 p and -0.010976 q in beta_1s; +0.068309 q and -0.010976 p in beta_1c.

    The +q sign in beta_1c is the report's mrflap.m, kept as printed (section 12 item 7)."""
    np.testing.assert_allclose(partial("p"), [-0.068309, -0.010976], atol=5e-7)
    np.testing.assert_allclose(partial("q"), [-0.010976, +0.068309], atol=5e-7)
    # the cross terms are 1/Omega
    assert partial("p")[1] == pytest.approx(-1.0 / P.Omega, abs=5e-7)


def test_flapping_dihedral_term():
    """Section 8: -0.019016 theta_0 v in beta_1s (and the same theta_0 u in beta_1c).

    Mixed second difference d^2/(d theta_0 d v) isolates the theta_0 v coefficient."""
    h = 1e-3
    d_v = lambda th: partial("v", theta_0=th)  # noqa: E731
    d_u = lambda th: partial("u", theta_0=th)  # noqa: E731
    assert ((d_v(0.1 + h) - d_v(0.1 - h)) / (2 * h))[0] == pytest.approx(-0.019016, abs=5e-7)
    assert ((d_u(0.1 + h) - d_u(0.1 - h)) / (2 * h))[1] == pytest.approx(-0.019016, abs=5e-7)


def mrflap_as_printed(*, p, q, A_MR, B_MR, u, v, w, v_i, theta_0, magnitudes=False):
    """MODEL.md section 8's code form, transcribed independently; with `magnitudes`, the sum of
    the terms' absolute values (the arguments are then passed as magnitudes)."""
    k, pi = 0.3064032692e-6, math.pi
    sign = 1.0 if magnitudes else -1.0
    b1s = k / pi**2 * (
        sign * 194971.4399 * pi * theta_0 * v + 3263672.749 * pi**2 * A_MR + sign * 700378.9235 * pi * p
        + sign * 112540.4396 * pi * q + 818.9698850 * A_MR * u**2 + 2456.909655 * A_MR * v**2
        + 3275.879540 * v_i * v + sign * 3275.879540 * w * v + 1637.939770 * B_MR * u * v
    )
    b1c = k / pi**2 * (
        2456.909655 * B_MR * u**2 + 3263672.749 * pi**2 * B_MR + 818.9698850 * B_MR * v**2
        + sign * 112540.4396 * pi * p + 700378.9235 * pi * q + sign * 194971.4399 * pi * theta_0 * u
        + 3275.879540 * v_i * u + sign * 3275.879540 * w * u + 1637.939770 * A_MR * u * v
    )
    return b1s, b1c


# mrflap.m's printed numbers: each coefficient, times k/pi^2 and its powers of pi, against the
# form main_rotor_flapping derives from Omega and R (docs/model.md section 8). k and every
# coefficient are printed to 10 significant digits, each off by at most 5e-10 relative, so
# their product is known to 1e-9 relative.
PRINTED_DIGITS = 1e-9
PRINTED_FLAPPING = {  # name: (printed number, power of pi, derived value)
    "unit gain": (3263672.749, 2, lambda: 1.0),
    "cross rate": (112540.4396, 1, lambda: 1.0 / P.Omega),
    "dihedral": (194971.4399, 1, lambda: 8.0 / 3.0 / (P.Omega * P.R)),
    "mu^2 / 2": (818.9698850, 0, lambda: 0.5 / (P.Omega * P.R) ** 2),
    "3 mu^2 / 2": (2456.909655, 0, lambda: 1.5 / (P.Omega * P.R) ** 2),
    "inflow": (3275.879540, 0, lambda: 2.0 / (P.Omega * P.R) ** 2),
    "coupling": (1637.939770, 0, lambda: 1.0 / (P.Omega * P.R) ** 2),
    "on-axis rate": (700378.9235, 1, lambda: P.flap_rate_gain / P.Omega),
}


@pytest.mark.parametrize("name", sorted(PRINTED_FLAPPING))
def test_flapping_coefficients_are_mrflap_m_to_its_printed_digits(name):
    """Section 8: each coefficient the R-50 file gives equals mrflap.m's to its printed digits."""
    printed, pi_power, derived = PRINTED_FLAPPING[name]
    report = printed * 0.3064032692e-6 * math.pi ** (pi_power - 2)
    assert derived() == pytest.approx(report, rel=PRINTED_DIGITS, abs=0)


def test_flapping_matches_printed_code_form():
    """Section 8: main_rotor_flapping equals the printed (6.18)-(6.19) at random points, to the
    printed digits: within 1e-9 of the sum of the terms' magnitudes."""
    rng = np.random.default_rng(835)
    for _ in range(50):
        point = dict(
            p=rng.uniform(-2, 2), q=rng.uniform(-2, 2), A_MR=rng.uniform(-0.1, 0.1), B_MR=rng.uniform(-0.1, 0.1),
            u=rng.uniform(-15, 15), v=rng.uniform(-15, 15), w=rng.uniform(-10, 10),
            v_i=rng.uniform(0, 8), theta_0=rng.uniform(0, 0.175),
        )
        expected = mrflap_as_printed(**point)
        magnitude = mrflap_as_printed(**{name: abs(value) for name, value in point.items()}, magnitudes=True)
        got = rotor.main_rotor_flapping(P, **point)
        assert np.all(np.abs(np.subtract(got, expected)) <= PRINTED_DIGITS * np.array(magnitude))


def test_heavier_blade_or_faster_rotor_changes_the_flapping_as_the_equations_say():
    """Section 8 and 10: the flapping coefficients follow the file. Doubling Omega halves the
    rate terms; a heavier blade (I_b) lowers the flybar's Lock number gamma_e and so its damping."""
    fast = P.replace(Omega=2 * P.Omega)
    d_p = lambda params: (  # noqa: E731
        np.subtract(rotor.main_rotor_flapping(params, **{**ZERO_FLAP, "p": 1e-3}), rotor.main_rotor_flapping(params, **ZERO_FLAP))
        / 1e-3
    )
    np.testing.assert_allclose(d_p(fast), d_p(P) / 2, rtol=1e-9)
    heavy = P.replace(I_b=2 * P.I_b)
    assert heavy.gamma_e == pytest.approx(P.gamma_e / 2, rel=1e-12)
    state = dict(beta_CR1s=0.0, beta_CR1c=0.0, beta_CR1s_dot=0.0, beta_CR1c_dot=0.01, A_SP=0.0, B_SP=0.0,
                 p=0.0, q=0.0, p_dot=0.0, q_dot=0.0)
    damping = lambda params: rotor.control_rotor_derivatives(params, **state)[3] / 0.01  # noqa: E731
    assert damping(heavy) == pytest.approx(damping(P) / 2, rel=1e-12)


ZERO_FLAP = dict(p=0.0, q=0.0, A_MR=0.0, B_MR=0.0, u=0.0, v=0.0, w=0.0, v_i=0.0, theta_0=0.1)


# ------------------------------------------------------------------ section 9: mixer


def test_mixer_gains():
    """Section 9: A_MR = K_MR A_SP + K_CR b_CR1s, B_MR = K_MR B_SP - K_CR b_CR1c (K_MR 0.2, K_CR 0.8)."""
    A_MR, B_MR = rotor.mixer(P, A_SP=0.1, B_SP=-0.05, beta_CR1s=0.02, beta_CR1c=0.03)
    assert pytest.approx(0.2 * 0.1 + 0.8 * 0.02, abs=1e-15) == A_MR
    assert pytest.approx(0.2 * -0.05 - 0.8 * 0.03, abs=1e-15) == B_MR
    assert rotor.mixer(P, A_SP=1.0, B_SP=0.0, beta_CR1s=0.0, beta_CR1c=0.0) == pytest.approx((0.2, 0.0))
    assert rotor.mixer(P, A_SP=0.0, B_SP=0.0, beta_CR1s=0.0, beta_CR1c=1.0) == pytest.approx((0.0, -0.8))


# ------------------------------------------------------------------ section 4 + 8 solved together

SOLVE_CASES = [
    dict(u=0.0, v=0.0, w=0.0, p=0.0, q=0.0, A_MR=0.0, B_MR=0.0, theta_0=0.1026),
    dict(u=10.0, v=-2.0, w=1.0, p=0.3, q=-0.2, A_MR=0.02, B_MR=-0.03, theta_0=0.12),
    dict(u=-15.0, v=15.0, w=-10.0, p=-2.0, q=2.0, A_MR=-0.05, B_MR=0.05, theta_0=0.175),
    dict(u=5.0, v=5.0, w=5.0, p=0.0, q=0.0, A_MR=0.0, B_MR=0.0, theta_0=0.0),
]


@pytest.mark.parametrize("case", SOLVE_CASES, ids=range(len(SOLVE_CASES)))
def test_solve_main_rotor_is_a_joint_fixed_point(case):
    """Sections 4 + 8: (T, v_i, beta_1s, beta_1c) reproduce each other through both sub-models."""
    main = rotor.solve_main_rotor(P, **case)
    b1s, b1c = rotor.main_rotor_flapping(
        P, p=case["p"], q=case["q"], A_MR=case["A_MR"], B_MR=case["B_MR"],
        u=case["u"], v=case["v"], w=case["w"], v_i=main.v_i, theta_0=case["theta_0"],
    )
    assert (b1s, b1c) == pytest.approx((main.beta_1s, main.beta_1c), abs=1e-12)
    T, v_i = rotor.thrust_inflow(
        P, u=case["u"], v=case["v"], w=case["w"], beta_1s=main.beta_1s, beta_1c=main.beta_1c,
        theta_0=case["theta_0"],
    )
    assert pytest.approx(main.T, rel=1e-10, abs=1e-9) == T
    assert v_i == pytest.approx(main.v_i, rel=1e-10, abs=1e-10)
    r_thrust, r_inflow = inflow_residuals(
        main.T, main.v_i, u=case["u"], v=case["v"], w=case["w"],
        beta_1s=main.beta_1s, beta_1c=main.beta_1c, theta_0=case["theta_0"],
    )
    assert abs(r_thrust) <= 1e-10 * max(1.0, abs(main.T)) and abs(r_inflow) <= 1e-10 * max(1.0, main.v_i**2)


# ------------------------------------------------------------------ section 10: the flybar


def flybar_rates(x, *, A_SP=0.0, B_SP=0.0, p=0.0, q=0.0) -> np.ndarray:
    s, c, s_dot, c_dot = x
    return np.array(
        rotor.control_rotor_derivatives(
            P, beta_CR1s=s, beta_CR1c=c, beta_CR1s_dot=s_dot, beta_CR1c_dot=c_dot,
            A_SP=A_SP, B_SP=B_SP, p=p, q=q, p_dot=0.0, q_dot=0.0,
        )
    )


def flybar_matrix() -> np.ndarray:
    """The flybar's state matrix: its dynamics are affine in the state, so columns are exact."""
    f0 = flybar_rates(np.zeros(4))
    return np.column_stack([flybar_rates(e) - f0 for e in np.eye(4)])


@pytest.mark.parametrize(
    "A_SP,B_SP,p,q",
    [(0.1, 0.0, 0.0, 0.0), (0.0, 0.1, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.05, -0.03, 0.3, -0.7)],
)
def test_flybar_steady_response(A_SP, B_SP, p, q):
    """Section 10: steady b_CR1s = A_SP - (16/gamma_e) p/Omega + q/Omega,
    b_CR1c = -B_SP + (16/gamma_e) q/Omega + p/Omega (derivatives = 0 solved numerically)."""
    f0 = flybar_rates(np.zeros(4), A_SP=A_SP, B_SP=B_SP, p=p, q=q)
    steady = np.linalg.solve(flybar_matrix(), -f0)
    gamma_e, Omega = 2.71338, 91.1062  # MODEL.md sections 2 and 10, as printed
    expected_s = A_SP - 16 / gamma_e * p / Omega + q / Omega
    expected_c = -B_SP + 16 / gamma_e * q / Omega + p / Omega
    # the printed constants carry ~2e-6 relative rounding: 1e-6 absolute on rates of order 1 rad/s
    assert steady[0] == pytest.approx(expected_s, abs=1e-6)
    assert steady[1] == pytest.approx(expected_c, abs=1e-6)
    np.testing.assert_allclose(steady[2:], 0.0, atol=1e-12)


def test_flybar_steady_response_gives_unit_main_rotor_gain():
    """Section 10: through the mixer the main rotor follows the swash plate with unit gain."""
    for A_SP, B_SP in [(0.1, 0.0), (0.0, 0.1), (-0.07, 0.04)]:
        steady = np.linalg.solve(flybar_matrix(), -flybar_rates(np.zeros(4), A_SP=A_SP, B_SP=B_SP))
        A_MR, B_MR = rotor.mixer(P, A_SP=A_SP, B_SP=B_SP, beta_CR1s=steady[0], beta_CR1c=steady[1])
        assert pytest.approx((A_SP, B_SP), abs=1e-12) == (A_MR, B_MR)


def test_flybar_eigenvalues():
    """Section 10: eigenvalues -15.450 +- 180.893j and -15.450 +- 1.320j rad/s; tau = 0.0647 s."""
    eig = np.linalg.eigvals(flybar_matrix())
    fast = sorted((e for e in eig if abs(e.imag) > 90), key=lambda e: e.imag)
    slow = sorted((e for e in eig if abs(e.imag) < 90), key=lambda e: e.imag)
    assert len(fast) == len(slow) == 2
    for e, expected in zip(fast + slow, [-15.450 - 180.893j, -15.450 + 180.893j, -15.450 - 1.320j, -15.450 + 1.320j]):
        assert abs(e.real - expected.real) <= 5e-4
        assert abs(e.imag - expected.imag) <= 5e-4
    assert abs(-1.0 / slow[0].real - 0.0647) <= 5e-5


def test_flybar_step_response_time_and_cross_coupling():
    """Section 10: a unit A_SP step (p = q = 0) drives A_MR to 63 % in about 0.051 s, with at
    most about 12 % cross-coupling into B_MR.

    Integrated with DOP853 at rtol 1e-10 (error far below the tolerances). Tolerances: the
    spec prints 0.051 s and 12 %, i.e. two significant digits: +-0.0005 s on the time, and
    0.12 +- 0.005 on the coupling (so at most 0.125, inside the brief's <= 0.13)."""
    sol = solve_ivp(
        lambda t, x: flybar_rates(x, A_SP=1.0), (0.0, 0.6), np.zeros(4),
        method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True,
    )
    assert sol.success

    def mixed(t):
        s, c = sol.sol(t)[:2]
        return rotor.mixer(P, A_SP=1.0, B_SP=0.0, beta_CR1s=s, beta_CR1c=c)

    t63 = brentq(lambda t: mixed(t)[0] - 0.63, 1e-6, 0.2, xtol=1e-9)
    times = np.linspace(0.0, 0.6, 60001)
    A_MR, B_MR = (np.array(v) for v in zip(*(mixed(t) for t in times)))
    assert A_MR[0] == pytest.approx(0.2, abs=1e-12)  # the swash-plate link acts at once, K_MR
    assert np.all(A_MR[times < t63 - 1e-4] < 0.63)  # first crossing
    assert abs(t63 - 0.051) <= 5e-4
    cross = float(np.max(np.abs(B_MR)))
    assert abs(cross - 0.12) <= 5e-3
    assert A_MR[-1] == pytest.approx(1.0, abs=2e-3)  # unit gain after ~9 time constants
