"""The rotor sub-models of the report (docs/model.md sections 4-10), as pure scalar functions.

Body frame FRD, SI units, keyword arguments. Both plants call `evaluate_rotor` on their
own state, so the reference model and the MuJoCo plant differ only in the rigid body.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .errors import RotorConvergenceError
from .params import Params

_TOLERANCE = 1e-12  # m/s, on the induced velocity
_MAX_ITERATIONS = 60


def main_rotor_flapping(
    params: Params, *, p: float, q: float, A_MR: float, B_MR: float,
    u: float, v: float, w: float, v_i: float, theta_0: float,
) -> tuple[float, float]:
    """(beta_1s, beta_1c) [rad] of the main rotor's tip-path plane, (6.18)-(6.19), mrflap.m.

    Algebraic (the main rotor settles within a revolution). In advance ratios mu = (u, v) / (Omega R)
    and inflow ratio lambda = (v_i - w) / (Omega R), docs/model.md section 8:

        beta_1s = A_MR (1 + mu_u^2/2 + 3 mu_v^2/2) + B_MR mu_u mu_v - k p/Omega - q/Omega
                  - (8/3) theta_0 mu_v + 2 mu_v lambda
        beta_1c = B_MR (1 + 3 mu_u^2/2 + mu_v^2/2) + A_MR mu_u mu_v + k q/Omega - p/Omega
                  - (8/3) theta_0 mu_u + 2 mu_u lambda

    with k = `params.flap_rate_gain`. The pitch-rate term keeps the report's sign (section 12,
    item 7).
    """
    inv_omega = 1.0 / params.Omega
    inv_tip_speed = inv_omega / params.R
    mu_u, mu_v = u * inv_tip_speed, v * inv_tip_speed
    two_lambda = 2.0 * (v_i - w) * inv_tip_speed
    dihedral = (8.0 / 3.0) * theta_0
    rate = params.flap_rate_gain * inv_omega
    beta_1s = (
        A_MR * (1.0 + 0.5 * mu_u * mu_u + 1.5 * mu_v * mu_v) + B_MR * mu_u * mu_v
        - rate * p - inv_omega * q + (two_lambda - dihedral) * mu_v
    )
    beta_1c = (
        B_MR * (1.0 + 1.5 * mu_u * mu_u + 0.5 * mu_v * mu_v) + A_MR * mu_u * mu_v
        + rate * q - inv_omega * p + (two_lambda - dihedral) * mu_u
    )
    return beta_1s, beta_1c


def flapping_per_inflow(params: Params, u: float, v: float) -> tuple[float, float]:
    """d(beta_1s, beta_1c) / d v_i: the flapping is affine in v_i (its 2 mu lambda terms)."""
    scale = 2.0 / (params.Omega * params.R) ** 2
    return scale * v, scale * u


def _inflow_map(
    params: Params, u: float, v: float, w_r: float, theta_0: float, v_i: float, dw_r: float,
) -> tuple[float, float, float]:
    """One pass of (6.1)-(6.7) at a guessed v_i: (T, G(v_i), dG/dv_i).

    `w_r` is the rotor-normal inflow (6.3) at this v_i and `dw_r` its derivative d w_r / d v_i
    (non-zero when the flapping, and so the disc's tilt, depends on v_i). G is the inflow that
    the thrust at v_i demands; the solution is its fixed point.
    """
    k_thrust = params.thrust_constant
    two_rho_a = 2.0 * params.rho * params.A
    thrust = (w_r + (2.0 / 3.0) * params.Omega * params.R * theta_0 - v_i) * k_thrust  # (6.1), (6.4)
    half_vhat2 = 0.5 * (u * u + v * v + w_r * (w_r - 2.0 * v_i))  # (6.6)
    t = thrust / two_rho_a
    root = math.hypot(half_vhat2, t)
    g2 = max(root - half_vhat2, 0.0)  # (6.2): v_i^2, >= 0 up to rounding
    g = math.sqrt(g2)
    if g == 0.0:
        return thrust, 0.0, 0.0
    d_half_vhat2 = w_r * dw_r - dw_r * v_i - w_r
    d_t = k_thrust * (dw_r - 1.0) / two_rho_a
    d_g2 = (half_vhat2 * d_half_vhat2 + t * d_t) / root - d_half_vhat2
    return thrust, g, d_g2 / (2.0 * g)


def _solve(params: Params, u: float, v: float, w_r0: float, dw_r: float, theta_0: float, context):
    """(T, v_i): the root of h(v_i) = v_i - G(v_i) by Newton's method in a shrinking bracket.

    The inflow w_r = w_r0 + dw_r v_i is affine in v_i. h(0) = -G(0) <= 0 and h grows without
    bound (G grows like sqrt(v_i)), so a root is always bracketed; a Newton step that leaves
    the bracket is replaced by bisection (or by doubling while no upper bound is known). The
    report iterated 10 times from the previous sample; this converges from a fixed start, the
    exact hover solution v^2 = a (w_b - v), so the result is a function of the arguments alone.
    """
    a = params.thrust_constant / (2.0 * params.rho * params.A)
    w_b0 = w_r0 + (2.0 / 3.0) * params.Omega * params.R * theta_0
    v_i = 0.5 * (math.sqrt(a * a + 4.0 * a * w_b0) - a) if w_b0 > 0.0 else 0.0
    low, high = 0.0, math.inf
    for _ in range(_MAX_ITERATIONS):
        thrust, g, dg = _inflow_map(params, u, v, w_r0 + dw_r * v_i, theta_0, v_i, dw_r)
        h = v_i - g
        if h == 0.0:
            return thrust, v_i
        if h < 0.0:
            low = v_i
        else:
            high = v_i
        slope = 1.0 - dg
        v_new = v_i - h / slope if slope > 0.0 else math.nan
        if not low < v_new < high:
            v_new = 0.5 * (low + high) if high < math.inf else 2.0 * v_i + 1.0
        if abs(v_new - v_i) <= _TOLERANCE * (1.0 + v_i):
            return _inflow_map(params, u, v, w_r0 + dw_r * v_new, theta_0, v_new, dw_r)[0], v_new
        v_i = v_new
    raise RotorConvergenceError(f"thrust/inflow did not converge in {_MAX_ITERATIONS} iterations at {context()}")


def thrust_inflow(
    params: Params, *, u: float, v: float, w: float, beta_1s: float, beta_1c: float, theta_0: float,
) -> tuple[float, float]:
    """(T [N], v_i [m/s]) for a given tip-path plane, (6.1)-(6.7) solved to convergence."""
    w_r = w + (beta_1c + params.i_s) * u - beta_1s * v  # (6.3)
    return _solve(params, u, v, w_r, 0.0, theta_0, lambda: dict(u=u, v=v, w=w, theta_0=theta_0))


class MainRotor(NamedTuple):
    T: float  # N, thrust along the TPP normal
    v_i: float  # m/s, induced velocity
    beta_1s: float  # rad, lateral flapping
    beta_1c: float  # rad, longitudinal flapping


def solve_main_rotor(
    params: Params, *, u: float, v: float, w: float, p: float, q: float,
    A_MR: float, B_MR: float, theta_0: float,
) -> MainRotor:
    """Thrust, inflow and flapping solved together: the flapping needs v_i (6.18)-(6.19),
    the thrust needs the flapping (6.3).

    The flapping is affine in v_i, beta = beta(v_i = 0) + v_i d beta / d v_i, so the disc's
    inflow w_r is affine in v_i too and the coupled problem is one scalar equation.
    """
    beta_1s, beta_1c = main_rotor_flapping(
        params, p=p, q=q, A_MR=A_MR, B_MR=B_MR, u=u, v=v, w=w, v_i=0.0, theta_0=theta_0
    )
    d_beta_1s, d_beta_1c = flapping_per_inflow(params, u, v)
    w_r0 = w + (beta_1c + params.i_s) * u - beta_1s * v  # (6.3) at v_i = 0
    dw_r = d_beta_1c * u - d_beta_1s * v  # d/dv_i of (beta_1c u - beta_1s v)

    def context() -> dict[str, float]:
        return dict(u=u, v=v, w=w, p=p, q=q, A_MR=A_MR, B_MR=B_MR, theta_0=theta_0)

    thrust, v_i = _solve(params, u, v, w_r0, dw_r, theta_0, context)
    return MainRotor(thrust, v_i, beta_1s + d_beta_1s * v_i, beta_1c + d_beta_1c * v_i)


def main_rotor_drag(params: Params, T: float) -> float:
    """Main-rotor drag torque Q [N m] (5.24); negative: the rotor turns clockwise from above."""
    return -(params.A_Q * abs(T) ** 1.5 + params.B_Q)


def mixer(params: Params, *, A_SP: float, B_SP: float, beta_CR1s: float, beta_CR1c: float) -> tuple[float, float]:
    """Main-rotor cyclic (A_MR, B_MR) [rad] from swash plate and control rotor (6.10)-(6.11)."""
    return params.K_MR * A_SP + params.K_CR * beta_CR1s, params.K_MR * B_SP - params.K_CR * beta_CR1c


def tail_rotor_thrust(params: Params, *, T: float, beta_1s: float, beta_1c: float, u_ped: float) -> float:
    """Tail-rotor force T_TR [N] along +y_b (6.9), with the code's pedal sign (docs/model.md 6).

    The yaw gyro is ideal: T_TR cancels the main rotor's yaw torque (its force's moment arm
    and its drag), so the net yaw torque is u_ped l_t.
    """
    return _wrench(params, T, u_ped, beta_1s, beta_1c)[2]


def rotor_wrench(
    params: Params, *, T: float, u_ped: float, beta_1s: float, beta_1c: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Rotor force and torque about the COG in FRD (5.12), (5.28), (5.29); no gravity."""
    force, torque, _, _ = _wrench(params, T, u_ped, beta_1s, beta_1c)
    return force, torque


def _wrench(params: Params, T: float, u_ped: float, beta_1s: float, beta_1c: float):
    """(force, torque, T_TR, Q): the main rotor along the TPP normal (5.12), its drag torque
    along the same normal (5.24), (5.28), the tail rotor (6.9), moments about the COG (5.29)."""
    sb1s, cb1s = math.sin(beta_1s), math.cos(beta_1s)
    sb1c, cb1c = math.sin(beta_1c), math.cos(beta_1c)
    f_x, f_y, f_z = -T * sb1c, T * sb1s, -T * cb1s * cb1c
    drag = main_rotor_drag(params, T)
    r_x, r_y, r_z = params.l_m, params.y_m, -params.h_m  # main-rotor hub
    t_x, t_z = -params.l_t, -params.h_t  # tail-rotor hub (y = 0)
    yaw_main = r_x * f_y - r_y * f_x + drag * cb1s * cb1c  # what the tail rotor cancels
    t_tr = yaw_main / params.l_t - u_ped
    force = (f_x, f_y + t_tr, f_z)
    torque = (
        r_y * f_z - r_z * f_y - t_z * t_tr + drag * sb1c,
        r_z * f_x - r_x * f_z - drag * sb1s,
        yaw_main + t_x * t_tr,
    )
    return force, torque, t_tr, drag


def control_rotor_derivatives(
    params: Params, *, beta_CR1s: float, beta_CR1c: float, beta_CR1s_dot: float, beta_CR1c_dot: float,
    A_SP: float, B_SP: float, p: float, q: float, p_dot: float, q_dot: float,
) -> tuple[float, float, float, float]:
    """Time derivatives of (beta_CR1s, beta_CR1c, beta_CR1s_dot, beta_CR1c_dot), docs/model.md 10.

    The flybar's multiblade flapping under swash-plate feathering A_SP cos Psi + B_SP sin Psi
    and body rates, derived in docs/model.md section 10 in place of the report's garbled
    (6.12)-(6.17); with g = gamma_e / 8:
        c'' = Omega^2 g (A_SP - s) - 2 Omega s' - g Omega c' - 2 Omega p + g Omega q + q'
        s'' = Omega^2 g (B_SP + c) + 2 Omega c' - g Omega s' - 2 Omega q - g Omega p - p'
    """
    omega = params.Omega
    g_omega = params.gamma_e / 8.0 * omega
    c_ddot = (
        g_omega * omega * (A_SP - beta_CR1s) - 2.0 * omega * beta_CR1s_dot - g_omega * beta_CR1c_dot
        - 2.0 * omega * p + g_omega * q + q_dot
    )
    s_ddot = (
        g_omega * omega * (B_SP + beta_CR1c) + 2.0 * omega * beta_CR1c_dot - g_omega * beta_CR1s_dot
        - 2.0 * omega * q - g_omega * p - p_dot
    )
    return beta_CR1s_dot, beta_CR1c_dot, s_ddot, c_ddot


class RotorOutput(NamedTuple):
    force: tuple[float, float, float]  # N, FRD, rotors only
    torque: tuple[float, float, float]  # N m, FRD, about the COG
    main_rotor: MainRotor
    A_MR: float  # rad, mixed cyclic
    B_MR: float  # rad
    T_TR: float  # N, tail-rotor force along +y_b
    Q: float  # N m, main-rotor drag torque


def evaluate_rotor(
    params: Params, *, u: float, v: float, w: float, p: float, q: float,
    beta_CR1s: float, beta_CR1c: float, u_lat: float, u_long: float, u_col: float, u_ped: float,
) -> RotorOutput:
    """The whole rotor system at one instant: mixer -> thrust/inflow/flapping -> wrench."""
    A_MR, B_MR = mixer(params, A_SP=u_lat, B_SP=u_long, beta_CR1s=beta_CR1s, beta_CR1c=beta_CR1c)
    main = solve_main_rotor(params, u=u, v=v, w=w, p=p, q=q, A_MR=A_MR, B_MR=B_MR, theta_0=u_col)
    force, torque, t_tr, drag = _wrench(params, main.T, u_ped, main.beta_1s, main.beta_1c)
    return RotorOutput(force, torque, main, A_MR, B_MR, t_tr, drag)
