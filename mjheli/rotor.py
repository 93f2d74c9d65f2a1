"""The rotor sub-models of the report (docs/model.md sections 4-10), as compiled scalar kernels.

Body frame FRD, SI units. Each sub-model is a `mjheli.compiled.kernel` taking the parameter
vector `Params.vector` and scalars; both plants, the linearisation and the recording call these
same kernels (through the keyword-argument functions below, or directly from other kernels),
so the reference model and the MuJoCo plant differ only in the rigid body. Kernels report a
failed solve by a flag, and the Python functions raise `RotorConvergenceError`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .compiled import inline_kernel
from .errors import RotorConvergenceError
from .params import PARAM_INDEX, Params

_TOLERANCE = 1e-12  # m/s, on the induced velocity
_MAX_ITERATIONS = 60

# Where the kernels find each parameter in Params.vector (compile-time constants).
_R, _OMEGA = PARAM_INDEX["R"], PARAM_INDEX["Omega"]
_THRUST_CONSTANT, _I_S, _FLAP_RATE = PARAM_INDEX["thrust_constant"], PARAM_INDEX["i_s"], PARAM_INDEX["flap_rate_gain"]
_A_Q, _B_Q, _K_MR, _K_CR = PARAM_INDEX["A_Q"], PARAM_INDEX["B_Q"], PARAM_INDEX["K_MR"], PARAM_INDEX["K_CR"]
_L_M, _Y_M, _H_M, _L_T, _H_T = (PARAM_INDEX[name] for name in ("l_m", "y_m", "h_m", "l_t", "h_t"))
_GAMMA_E = PARAM_INDEX["gamma_e"]
_INV_OMEGA, _INV_TIP_SPEED = PARAM_INDEX["inv_Omega"], PARAM_INDEX["inv_tip_speed"]
_INV_TWO_RHO_A, _INV_L_T = PARAM_INDEX["inv_two_rho_A"], PARAM_INDEX["inv_l_t"]


@inline_kernel
def flapping(pv, p, q, A_MR, B_MR, u, v, w, v_i, theta_0):
    """(beta_1s, beta_1c) [rad] of the main rotor's tip-path plane, (6.18)-(6.19), mrflap.m.

    Algebraic (the main rotor settles within a revolution). In advance ratios mu = (u, v) / (Omega R)
    and inflow ratio lambda = (v_i - w) / (Omega R), docs/model.md section 8:

        beta_1s = A_MR (1 + mu_u^2/2 + 3 mu_v^2/2) + B_MR mu_u mu_v - k p/Omega - q/Omega
                  - (8/3) theta_0 mu_v + 2 mu_v lambda
        beta_1c = B_MR (1 + 3 mu_u^2/2 + mu_v^2/2) + A_MR mu_u mu_v + k q/Omega - p/Omega
                  - (8/3) theta_0 mu_u + 2 mu_u lambda

    with k = `flap_rate_gain`. The pitch-rate term keeps the report's sign (section 12, item 7).
    """
    inv_omega, inv_tip_speed = pv[_INV_OMEGA], pv[_INV_TIP_SPEED]
    mu_u, mu_v = u * inv_tip_speed, v * inv_tip_speed
    two_lambda = 2.0 * (v_i - w) * inv_tip_speed
    dihedral = (8.0 / 3.0) * theta_0
    rate = pv[_FLAP_RATE] * inv_omega
    beta_1s = (
        A_MR * (1.0 + 0.5 * mu_u * mu_u + 1.5 * mu_v * mu_v) + B_MR * mu_u * mu_v
        - rate * p - inv_omega * q + (two_lambda - dihedral) * mu_v
    )
    beta_1c = (
        B_MR * (1.0 + 1.5 * mu_u * mu_u + 0.5 * mu_v * mu_v) + A_MR * mu_u * mu_v
        + rate * q - inv_omega * p + (two_lambda - dihedral) * mu_u
    )
    return beta_1s, beta_1c


@inline_kernel
def flapping_per_inflow(pv, u, v):
    """d(beta_1s, beta_1c) / d v_i: the flapping is affine in v_i (its 2 mu lambda terms)."""
    scale = 2.0 * pv[_INV_TIP_SPEED] * pv[_INV_TIP_SPEED]
    return scale * v, scale * u


@inline_kernel
def _inflow_map(pv, u, v, w_r, theta_0, v_i, dw_r):
    """One pass of (6.1)-(6.6) at a guessed v_i: (T, G(v_i), dG/dv_i).

    `w_r` is the rotor-normal inflow (6.3) at this v_i and `dw_r` its derivative d w_r / d v_i
    (non-zero when the flapping, and so the disc's tilt, depends on v_i). G is the inflow that
    the thrust at v_i demands; the solution is its fixed point.
    """
    k_thrust, inv_two_rho_a = pv[_THRUST_CONSTANT], pv[_INV_TWO_RHO_A]
    thrust = (w_r + (2.0 / 3.0) * pv[_OMEGA] * pv[_R] * theta_0 - v_i) * k_thrust  # (6.1), (6.7)
    half_vhat2 = 0.5 * (u * u + v * v + w_r * (w_r - 2.0 * v_i))  # (6.6)
    t = thrust * inv_two_rho_a
    root = math.sqrt(half_vhat2 * half_vhat2 + t * t)
    g2 = max(root - half_vhat2, 0.0)  # (6.2): v_i^2, >= 0 up to rounding
    g = math.sqrt(g2)
    if g == 0.0:
        return thrust, 0.0, 0.0
    d_half_vhat2 = w_r * dw_r - dw_r * v_i - w_r
    d_t = k_thrust * (dw_r - 1.0) * inv_two_rho_a
    d_g2 = (half_vhat2 * d_half_vhat2 + t * d_t) / root - d_half_vhat2
    return thrust, g, 0.5 * d_g2 / g


@inline_kernel
def solve_inflow(pv, u, v, w_r0, dw_r, theta_0):
    """(T, v_i, converged): the root of h(v_i) = v_i - G(v_i) by Newton's method in a shrinking bracket.

    The inflow w_r = w_r0 + dw_r v_i is affine in v_i. h(0) = -G(0) <= 0 and h grows without
    bound (G grows like sqrt(v_i)), so a root is always bracketed; a Newton step that leaves
    the bracket is replaced by bisection (or by doubling while no upper bound is known). The
    report iterated 10 times from the previous sample; this converges from a fixed start, the
    exact hover solution v^2 = a (w_b - v), so the result is a function of the arguments alone.
    """
    a = pv[_THRUST_CONSTANT] * pv[_INV_TWO_RHO_A]
    w_b0 = w_r0 + (2.0 / 3.0) * pv[_OMEGA] * pv[_R] * theta_0
    v_i = 0.5 * (math.sqrt(a * a + 4.0 * a * w_b0) - a) if w_b0 > 0.0 else 0.0
    low, high = 0.0, math.inf
    for _ in range(_MAX_ITERATIONS):
        thrust, g, dg = _inflow_map(pv, u, v, w_r0 + dw_r * v_i, theta_0, v_i, dw_r)
        h = v_i - g
        if h == 0.0:
            return thrust, v_i, True
        if h < 0.0:
            low = v_i
        else:
            high = v_i
        slope = 1.0 - dg
        v_new = v_i - h / slope if slope > 0.0 else math.nan
        if not low < v_new < high:
            v_new = 0.5 * (low + high) if high < math.inf else 2.0 * v_i + 1.0
        if abs(v_new - v_i) <= _TOLERANCE * (1.0 + v_i):
            thrust = (w_r0 + dw_r * v_new + (2.0 / 3.0) * pv[_OMEGA] * pv[_R] * theta_0 - v_new) * pv[_THRUST_CONSTANT]  # (6.1)
            return thrust, v_new, True
        v_i = v_new
    return math.nan, math.nan, False


@inline_kernel
def main_rotor(pv, u, v, w, p, q, A_MR, B_MR, theta_0):
    """(T, v_i, beta_1s, beta_1c, converged): thrust, inflow and flapping solved together; the
    flapping needs v_i (6.18)-(6.19), the thrust needs the flapping (6.3).

    The flapping is affine in v_i, beta = beta(v_i = 0) + v_i d beta / d v_i, so the disc's
    inflow w_r is affine in v_i too and the coupled problem is one scalar equation.
    """
    beta_1s, beta_1c = flapping(pv, p, q, A_MR, B_MR, u, v, w, 0.0, theta_0)
    d_beta_1s, d_beta_1c = flapping_per_inflow(pv, u, v)
    w_r0 = w + (beta_1c + pv[_I_S]) * u - beta_1s * v  # (6.3) at v_i = 0
    dw_r = d_beta_1c * u - d_beta_1s * v  # d/dv_i of (beta_1c u - beta_1s v)
    thrust, v_i, converged = solve_inflow(pv, u, v, w_r0, dw_r, theta_0)
    return thrust, v_i, beta_1s + d_beta_1s * v_i, beta_1c + d_beta_1c * v_i, converged


@inline_kernel
def drag(pv, T):
    """Main-rotor drag torque Q [N m] (5.24); negative: the rotor turns clockwise from above."""
    magnitude = abs(T)
    return -(pv[_A_Q] * magnitude * math.sqrt(magnitude) + pv[_B_Q])


@inline_kernel
def mix(pv, A_SP, B_SP, beta_CR1s, beta_CR1c):
    """Main-rotor cyclic (A_MR, B_MR) [rad] from swash plate and control rotor (6.10)-(6.11)."""
    return pv[_K_MR] * A_SP + pv[_K_CR] * beta_CR1s, pv[_K_MR] * B_SP - pv[_K_CR] * beta_CR1c


@inline_kernel
def wrench(pv, T, u_ped, beta_1s, beta_1c):
    """(f_x, f_y, f_z, L, M, N, T_TR, Q): the main rotor along the TPP normal (5.12), its drag
    torque along the same normal (5.24), (5.28), the tail rotor (6.9), moments about the COG
    (5.29); FRD, no gravity.

    The yaw gyro is ideal: T_TR cancels the main rotor's yaw torque (its force's moment arm
    and its drag), so the net yaw torque is u_ped l_t, with the code's pedal sign (section 6).
    """
    sb1s, cb1s = math.sin(beta_1s), math.cos(beta_1s)
    sb1c, cb1c = math.sin(beta_1c), math.cos(beta_1c)
    f_x, f_y, f_z = -T * sb1c, T * sb1s, -T * cb1s * cb1c
    q_drag = drag(pv, T)
    r_x, r_y, r_z = pv[_L_M], pv[_Y_M], -pv[_H_M]  # main-rotor hub
    t_x, t_z = -pv[_L_T], -pv[_H_T]  # tail-rotor hub (y = 0)
    yaw_main = r_x * f_y - r_y * f_x + q_drag * cb1s * cb1c  # what the tail rotor cancels
    t_tr = yaw_main * pv[_INV_L_T] - u_ped
    return (
        f_x, f_y + t_tr, f_z,
        r_y * f_z - r_z * f_y - t_z * t_tr + q_drag * sb1c,
        r_z * f_x - r_x * f_z - q_drag * sb1s,
        yaw_main + t_x * t_tr,
        t_tr, q_drag,
    )


@inline_kernel
def control_rotor_rates(pv, beta_CR1s, beta_CR1c, beta_CR1s_dot, beta_CR1c_dot, A_SP, B_SP, p, q, p_dot, q_dot):
    """Time derivatives of (beta_CR1s, beta_CR1c, beta_CR1s_dot, beta_CR1c_dot), docs/model.md 10.

    The flybar's multiblade flapping under swash-plate feathering A_SP cos Psi + B_SP sin Psi
    and body rates, derived in docs/model.md section 10 in place of the report's garbled
    (6.12)-(6.17); with g = gamma_e / 8:
        c'' = Omega^2 g (A_SP - s) - 2 Omega s' - g Omega c' - 2 Omega p + g Omega q + q'
        s'' = Omega^2 g (B_SP + c) + 2 Omega c' - g Omega s' - 2 Omega q - g Omega p - p'
    """
    omega = pv[_OMEGA]
    g_omega = pv[_GAMMA_E] / 8.0 * omega
    c_ddot = (
        g_omega * omega * (A_SP - beta_CR1s) - 2.0 * omega * beta_CR1s_dot - g_omega * beta_CR1c_dot
        - 2.0 * omega * p + g_omega * q + q_dot
    )
    s_ddot = (
        g_omega * omega * (B_SP + beta_CR1c) + 2.0 * omega * beta_CR1c_dot - g_omega * beta_CR1s_dot
        - 2.0 * omega * q - g_omega * p - p_dot
    )
    return beta_CR1s_dot, beta_CR1c_dot, s_ddot, c_ddot


@inline_kernel
def rotor(pv, u, v, w, p, q, beta_CR1s, beta_CR1c, u_lat, u_long, u_col, u_ped):
    """The whole rotor system at one instant: mixer -> thrust/inflow/flapping -> wrench.

    Returns (f_x, f_y, f_z, L, M, N, T, v_i, beta_1s, beta_1c, A_MR, B_MR, T_TR, Q, converged).
    """
    A_MR, B_MR = mix(pv, u_lat, u_long, beta_CR1s, beta_CR1c)
    T, v_i, beta_1s, beta_1c, converged = main_rotor(pv, u, v, w, p, q, A_MR, B_MR, u_col)
    f_x, f_y, f_z, L, M, N, t_tr, q_drag = wrench(pv, T, u_ped, beta_1s, beta_1c)
    return f_x, f_y, f_z, L, M, N, T, v_i, beta_1s, beta_1c, A_MR, B_MR, t_tr, q_drag, converged


# --- the same physics with keyword arguments and a Params object, for Python callers -------------


def _not_converged(where: str, **arguments: float) -> RotorConvergenceError:
    values = ", ".join(f"{name}={float(value):.6g}" for name, value in arguments.items())
    return RotorConvergenceError(f"{where} did not converge in {_MAX_ITERATIONS} iterations at {values}")


def main_rotor_flapping(
    params: Params, *, p: float, q: float, A_MR: float, B_MR: float,
    u: float, v: float, w: float, v_i: float, theta_0: float,
) -> tuple[float, float]:
    """(beta_1s, beta_1c) [rad], (6.18)-(6.19): `flapping`."""
    return flapping(params.vector, p, q, A_MR, B_MR, u, v, w, v_i, theta_0)


def thrust_inflow(
    params: Params, *, u: float, v: float, w: float, beta_1s: float, beta_1c: float, theta_0: float,
) -> tuple[float, float]:
    """(T [N], v_i [m/s]) for a given tip-path plane, (6.1)-(6.7) solved to convergence."""
    w_r = w + (beta_1c + params.i_s) * u - beta_1s * v  # (6.3)
    thrust, v_i, converged = solve_inflow(params.vector, u, v, w_r, 0.0, theta_0)
    if not converged:
        raise _not_converged("thrust/inflow", u=u, v=v, w=w, theta_0=theta_0)
    return thrust, v_i


class MainRotor(NamedTuple):
    T: float  # N, thrust along the TPP normal
    v_i: float  # m/s, induced velocity
    beta_1s: float  # rad, lateral flapping
    beta_1c: float  # rad, longitudinal flapping


def solve_main_rotor(
    params: Params, *, u: float, v: float, w: float, p: float, q: float,
    A_MR: float, B_MR: float, theta_0: float,
) -> MainRotor:
    """Thrust, inflow and flapping solved together: `main_rotor`."""
    *solution, converged = main_rotor(params.vector, u, v, w, p, q, A_MR, B_MR, theta_0)
    if not converged:
        raise _not_converged("thrust/inflow/flapping", u=u, v=v, w=w, p=p, q=q, A_MR=A_MR, B_MR=B_MR, theta_0=theta_0)
    return MainRotor(*solution)


def main_rotor_drag(params: Params, T: float) -> float:
    """Main-rotor drag torque Q [N m] (5.24): `drag`."""
    return drag(params.vector, T)


def mixer(params: Params, *, A_SP: float, B_SP: float, beta_CR1s: float, beta_CR1c: float) -> tuple[float, float]:
    """Main-rotor cyclic (A_MR, B_MR) [rad] (6.10)-(6.11): `mix`."""
    return mix(params.vector, A_SP, B_SP, beta_CR1s, beta_CR1c)


def tail_rotor_thrust(params: Params, *, T: float, beta_1s: float, beta_1c: float, u_ped: float) -> float:
    """Tail-rotor force T_TR [N] along +y_b (6.9): `wrench`."""
    return wrench(params.vector, T, u_ped, beta_1s, beta_1c)[6]


def rotor_wrench(
    params: Params, *, T: float, u_ped: float, beta_1s: float, beta_1c: float,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Rotor force and torque about the COG in FRD (5.12), (5.28), (5.29); no gravity: `wrench`."""
    f_x, f_y, f_z, L, M, N, _, _ = wrench(params.vector, T, u_ped, beta_1s, beta_1c)
    return (f_x, f_y, f_z), (L, M, N)


def control_rotor_derivatives(
    params: Params, *, beta_CR1s: float, beta_CR1c: float, beta_CR1s_dot: float, beta_CR1c_dot: float,
    A_SP: float, B_SP: float, p: float, q: float, p_dot: float, q_dot: float,
) -> tuple[float, float, float, float]:
    """d/dt of the four control-rotor states, docs/model.md 10: `control_rotor_rates`."""
    return control_rotor_rates(
        params.vector, beta_CR1s, beta_CR1c, beta_CR1s_dot, beta_CR1c_dot, A_SP, B_SP, p, q, p_dot, q_dot
    )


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
    """The whole rotor system at one instant: `rotor`."""
    out = rotor(params.vector, u, v, w, p, q, beta_CR1s, beta_CR1c, u_lat, u_long, u_col, u_ped)
    if not out[-1]:
        raise _not_converged("thrust/inflow/flapping", u=u, v=v, w=w, p=p, q=q, u_col=u_col)
    return RotorOutput(out[0:3], out[3:6], MainRotor(*out[6:10]), *out[10:14])
