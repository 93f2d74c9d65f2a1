"""The rotor sub-models of the report (docs/model.md sections 4-10), as compiled scalar kernels.

Body frame FRD, SI units. Each sub-model is a `mjheli.physics.compiled.kernel` taking the parameter
vector `Params.vector` and scalars; both plants, the linearisation and the recording call these
same kernels (through the keyword-argument functions below, or directly from other kernels),
so the reference model and the MuJoCo plant differ only in the rigid body. Kernels report a
failed solve by a flag, and the Python functions raise `RotorConvergenceError`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from mjheli.errors import InputError, RotorConvergenceError
from mjheli.physics.compiled import inline_kernel
from mjheli.physics.params import PARAM_INDEX, Params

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
_RHO, _GAMMA_TAU = PARAM_INDEX["rho"], PARAM_INDEX["flapping_time_constant"]
_HUB_SPRING, _K_BETA = PARAM_INDEX["hub_spring"], PARAM_INDEX["K_beta"]
_GROUND_EFFECT, _SIGNED_INFLOW = PARAM_INDEX["ground_effect_code"], PARAM_INDEX["signed_inflow_code"]
_POWER_TORQUE, _PROFILE_POWER = PARAM_INDEX["power_torque_code"], PARAM_INDEX["profile_power"]
_FIRST_ORDER, _BLADE_ELEMENT_TAIL, _AIRFRAME, _FIRST_ORDER_CR = (
    PARAM_INDEX[name] for name in (
        "first_order_flapping_code", "blade_element_tail_rotor_code", "airframe_code", "first_order_control_rotor_code")
)
_R_T, _OMEGA_T, _TAIL_THRUST_CONSTANT = PARAM_INDEX["R_t"], PARAM_INDEX["Omega_t"], PARAM_INDEX["tail_thrust_constant"]
_K_GYRO, _T_GYRO = PARAM_INDEX["K_gyro"], PARAM_INDEX["T_gyro"]
_S_FX, _S_FY, _S_FZ = PARAM_INDEX["S_fx"], PARAM_INDEX["S_fy"], PARAM_INDEX["S_fz"]
_S_VF, _A_VF, _L_VF, _H_VF = (PARAM_INDEX[name] for name in ("S_vf", "a_vf", "l_vf", "h_vf"))
_S_HS, _A_HS, _L_HS, _H_HS = (PARAM_INDEX[name] for name in ("S_hs", "a_hs", "l_hs", "h_hs"))

# Ground effect (docs/model.md 18.4), hub heights over the ground in rotor radii: Cheeseman and
# Bennett's closed form up to CLOSED_FORM_TOP, faded out to exactly none at GROUND_EFFECT_TOP, and
# held at its value of GROUND_EFFECT_BOTTOM below it, where the image model is out of its range and
# the skids hold the hub anyway (0.497 R over the ground at touchdown).
GROUND_EFFECT_BOTTOM, CLOSED_FORM_TOP, GROUND_EFFECT_TOP = 0.5, 4.0, 5.0


@inline_kernel
def flapping(pv, p, q, p_a, q_a, A_MR, B_MR, u, v, w, v_i, theta_0):
    """(beta_1s, beta_1c) [rad] of the main rotor's tip-path plane, (6.18)-(6.19), mrflap.m.

    Algebraic (the main rotor settles within a revolution). In advance ratios mu = (u, v) / (Omega R)
    and inflow ratio lambda = (v_i - w) / (Omega R), docs/model.md section 8:

        beta_1s = A_MR (1 + mu_u^2/2 + 3 mu_v^2/2) + B_MR mu_u mu_v - k p/Omega - q_a/Omega
                  - (8/3) theta_0 mu_v + 2 mu_v lambda
        beta_1c = B_MR (1 + 3 mu_u^2/2 + mu_v^2/2) + A_MR mu_u mu_v + k q/Omega - p_a/Omega
                  - (8/3) theta_0 mu_u + 2 mu_u lambda

    with k = `flap_rate_gain`. (u, v, w) and (p_a, q_a) are the body's motion relative to the air,
    (p, q) its rates over the earth: the on-axis k terms are the blades' gyroscopic response to the
    shaft's rotation, the off-axis ones their motion through the air (docs/model.md section 16).
    The pitch-rate term keeps the report's sign (section 12, item 7).
    """
    inv_omega, inv_tip_speed = pv[_INV_OMEGA], pv[_INV_TIP_SPEED]
    mu_u, mu_v = u * inv_tip_speed, v * inv_tip_speed
    two_lambda = 2.0 * (v_i - w) * inv_tip_speed
    dihedral = (8.0 / 3.0) * theta_0
    rate = pv[_FLAP_RATE] * inv_omega
    beta_1s = (
        A_MR * (1.0 + 0.5 * mu_u * mu_u + 1.5 * mu_v * mu_v) + B_MR * mu_u * mu_v
        - rate * p - inv_omega * q_a + (two_lambda - dihedral) * mu_v
    )
    beta_1c = (
        B_MR * (1.0 + 1.5 * mu_u * mu_u + 0.5 * mu_v * mu_v) + A_MR * mu_u * mu_v
        + rate * q - inv_omega * p_a + (two_lambda - dihedral) * mu_u
    )
    return beta_1s, beta_1c


@inline_kernel
def steady_flapping(pv, p, q, p_a, q_a, A_MR, B_MR, u, v, w, v_i, theta_0):
    """(beta_1s, beta_1c) [rad] that first-order flapping relaxes to, docs/model.md 15.1.

    The quasi-steady solution of the multiblade flap equations of section 10, read for the main
    rotor (Lock number gamma, beta_1c = -c) with physically consistent signs, and a hub spring
    of non-dimensional stiffness k = `Params.hub_spring`. Without the spring,

        b_1s = A_MR (1 + mu_u^2/2 + 3 mu_v^2/2) + B_MR mu_u mu_v - (16/gamma) p/Omega + q_a/Omega
               - (8/3 theta_0 - 2 lambda) mu_v
        b_1c = B_MR (1 + 3 mu_u^2/2 + mu_v^2/2) + A_MR mu_u mu_v - (16/gamma) q/Omega - p_a/Omega
               + (8/3 theta_0 - 2 lambda) mu_u

    (the rotor flaps back with forward speed, away from a sideways one, and lags the body's rates
    in both axes). The (16/gamma) terms are gyroscopic and take the rates over the earth (p, q),
    the unit ones aerodynamic and take the rates relative to the air (p_a, q_a), like (u, v, w)
    (docs/model.md section 16). The spring couples the axes, g beta_1s - k beta_1c = g b_1s and
    k beta_1s + g beta_1c = g b_1c with g = gamma/8.
    """
    inv_omega, inv_tip_speed = pv[_INV_OMEGA], pv[_INV_TIP_SPEED]
    mu_u, mu_v = u * inv_tip_speed, v * inv_tip_speed
    speed_flapping = (8.0 / 3.0) * theta_0 - 2.0 * (v_i - w) * inv_tip_speed
    lag = pv[_GAMMA_TAU]  # 16 / (gamma Omega)
    b_1s = (
        A_MR * (1.0 + 0.5 * mu_u * mu_u + 1.5 * mu_v * mu_v) + B_MR * mu_u * mu_v
        - lag * p + inv_omega * q_a - speed_flapping * mu_v
    )
    b_1c = (
        B_MR * (1.0 + 1.5 * mu_u * mu_u + 0.5 * mu_v * mu_v) + A_MR * mu_u * mu_v
        - lag * q - inv_omega * p_a + speed_flapping * mu_u
    )
    k = pv[_HUB_SPRING]
    if k == 0.0:
        return b_1s, b_1c
    g = 2.0 * inv_omega / lag  # gamma / 8
    scale = g / (g * g + k * k)
    return scale * (g * b_1s + k * b_1c), scale * (g * b_1c - k * b_1s)


@inline_kernel
def flapping_per_inflow(pv, u, v):
    """d(beta_1s, beta_1c) / d v_i: the flapping is affine in v_i (its 2 mu lambda terms)."""
    scale = 2.0 * pv[_INV_TIP_SPEED] * pv[_INV_TIP_SPEED]
    return scale * v, scale * u


@inline_kernel
def ground_effect(pv, height):
    """Cheeseman and Bennett's k = 1 - (R / 4 z)^2 at a main-rotor hub `height` z [m] over the ground
    (docs/model.md 18.4): at equal induced power, the induced velocity in ground effect over the one
    in free air. Exactly 1.0 where the option is off, from 5 R up and where there is no ground
    (height inf); between 4 R and 5 R the deficit (R / 4 z)^2 fades out with a cubic smoothstep (C1);
    below R / 2 it is that of R / 2."""
    radius = pv[_R]
    if pv[_GROUND_EFFECT] == 0.0 or not height < GROUND_EFFECT_TOP * radius:
        return 1.0
    x = max(height / radius, GROUND_EFFECT_BOTTOM)
    deficit = (0.25 / x) ** 2
    if x > CLOSED_FORM_TOP:
        s = x - CLOSED_FORM_TOP
        deficit *= 1.0 - s * s * (3.0 - 2.0 * s)
    return 1.0 - deficit


@inline_kernel
def ground_inflow_factor(pv, height):
    """The induced velocity at a given thrust in ground effect over the one in free air, k^(3/2) with
    k = `ground_effect`: at equal induced power T v_i the thrust then grows by 1 / k and v_i falls by
    k, Cheeseman and Bennett's result (docs/model.md 18.4). Exactly 1.0 where k is."""
    k = ground_effect(pv, height)
    return k * math.sqrt(k)


@inline_kernel
def hub_height(pv, ground, z, phi, theta):
    """The main-rotor hub's height [m] over a ground at NED z `ground` (inf: none) of a body at NED
    z `z` and attitude (phi, theta): the hub sits at FRD (l_m, y_m, -h_m) from the COG."""
    if ground == math.inf:
        return math.inf
    st, ct = math.sin(theta), math.cos(theta)
    z_hub = z - st * pv[_L_M] + math.sin(phi) * ct * pv[_Y_M] - math.cos(phi) * ct * pv[_H_M]
    return ground - z_hub


@inline_kernel
def _inflow_map(k_thrust, inv_two_rho_a, omega, radius, u, v, w_r, theta_0, v_i, dw_r, ground):
    """One pass of (6.1)-(6.6) at a guessed v_i: (T, G(v_i), dG/dv_i), for a rotor of thrust
    constant `k_thrust` (6.1), 1 / (2 rho A), speed and radius.

    `w_r` is the rotor-normal inflow (6.3) at this v_i and `dw_r` its derivative d w_r / d v_i
    (non-zero when the flapping, and so the disc's tilt, depends on v_i). G is the inflow that
    the thrust at v_i demands, times `ground`, the ground's reduction of the induced velocity at a
    given thrust (1.0 in free air: the same floats); the solution is its fixed point.
    """
    thrust = (w_r + (2.0 / 3.0) * omega * radius * theta_0 - v_i) * k_thrust  # (6.1), (6.7)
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
    return thrust, g * ground, 0.5 * d_g2 / g * ground


@inline_kernel
def solve_inflow(pv, u, v, w_r0, dw_r, theta_0, ground):
    """`rotor_inflow` of the main rotor: (T, v_i, converged); `ground` as in `_inflow_map`.

    (6.2) takes v_i >= 0 at either sign of the thrust, so near flat pitch it has a second root
    with the thrust reversed (at flat pitch in hover or a slow climb T = -423 N for the R-50,
    v_i = 4.7 m/s), where the unbounded search may land although the blades' inflow asks for
    positive thrust: there the search is repeated in the bracket that ends at zero thrust. Where the blades'
    inflow at v_i = 0 asks for negative thrust, the report's (6.2) keeps v_i >= 0, and with
    `inflow = "signed"` the rotor is solved mirrored instead, as the tail rotor is (T and v_i change
    sign with the inflow and the pitch: momentum theory's induced velocity is along the thrust),
    docs/model.md 18.5. A solution with T >= 0 and a positive blade inflow is unchanged, to the bit.
    """
    k_thrust, inv_two_rho_a, omega, radius = pv[_THRUST_CONSTANT], pv[_INV_TWO_RHO_A], pv[_OMEGA], pv[_R]
    side = -1.0 if pv[_SIGNED_INFLOW] != 0.0 and w_r0 + (2.0 / 3.0) * omega * radius * theta_0 < 0.0 else 1.0
    w_r0, theta_0 = side * w_r0, side * theta_0  # w_r = w_r0 + dw_r v_i keeps its dw_r when both change sign
    thrust, v_i, converged = rotor_inflow(k_thrust, inv_two_rho_a, omega, radius, u, v, w_r0, dw_r, theta_0, math.inf, ground)
    if thrust < 0.0 and dw_r < 1.0:
        zero_thrust = (w_r0 + (2.0 / 3.0) * omega * radius * theta_0) / (1.0 - dw_r)  # (6.1) with w_r = w_r0 + dw_r v_i
        if zero_thrust > 0.0:
            thrust, v_i, converged = rotor_inflow(k_thrust, inv_two_rho_a, omega, radius, u, v, w_r0, dw_r, theta_0, zero_thrust, ground)
    return side * thrust, side * v_i, converged


@inline_kernel
def rotor_inflow(k_thrust, inv_two_rho_a, omega, radius, u, v, w_r0, dw_r, theta_0, upper, ground):
    """(T, v_i, converged): the root of h(v_i) = v_i - G(v_i) by Newton's method in a shrinking
    bracket [0, `upper`], for the rotor of `_inflow_map` (and its `ground` factor) with in-plane
    velocities u, v.

    The inflow w_r = w_r0 + dw_r v_i is affine in v_i. h(0) = -G(0) <= 0 and h grows without
    bound (G grows like sqrt(v_i)), so a root is always bracketed; a Newton step that leaves
    the bracket is replaced by bisection (or by doubling while no upper bound is known). The
    report iterated 10 times from the previous sample; this converges from a fixed start, the
    exact hover solution v^2 = a (w_b - v), so the result is a function of the arguments alone.
    """
    a = k_thrust * inv_two_rho_a
    w_b0 = w_r0 + (2.0 / 3.0) * omega * radius * theta_0
    v_i = 0.5 * (math.sqrt(a * a + 4.0 * a * w_b0) - a) if w_b0 > 0.0 else 0.0
    low, high = 0.0, upper
    for _ in range(_MAX_ITERATIONS):
        thrust, g, dg = _inflow_map(k_thrust, inv_two_rho_a, omega, radius, u, v, w_r0 + dw_r * v_i, theta_0, v_i, dw_r, ground)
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
            thrust = (w_r0 + dw_r * v_new + (2.0 / 3.0) * omega * radius * theta_0 - v_new) * k_thrust  # (6.1)
            return thrust, v_new, True
        v_i = v_new
    return math.nan, math.nan, False


@inline_kernel
def main_rotor(pv, p, q, u_a, v_a, w_a, p_a, q_a, A_MR, B_MR, theta_0, ground):
    """(T, v_i, beta_1s, beta_1c, converged): thrust, inflow and flapping solved together; the
    flapping needs v_i (6.18)-(6.19), the thrust needs the flapping (6.3). (p, q) are the body's
    rates over the earth, (u_a, v_a, w_a, p_a, q_a) its motion relative to the air (`flapping`);
    `ground` scales the induced velocity (`_inflow_map`).

    The flapping is affine in v_i, beta = beta(v_i = 0) + v_i d beta / d v_i, so the disc's
    inflow w_r is affine in v_i too and the coupled problem is one scalar equation.
    """
    beta_1s, beta_1c = flapping(pv, p, q, p_a, q_a, A_MR, B_MR, u_a, v_a, w_a, 0.0, theta_0)
    d_beta_1s, d_beta_1c = flapping_per_inflow(pv, u_a, v_a)
    w_r0 = w_a + (beta_1c + pv[_I_S]) * u_a - beta_1s * v_a  # (6.3) at v_i = 0
    dw_r = d_beta_1c * u_a - d_beta_1s * v_a  # d/dv_i of (beta_1c u - beta_1s v)
    thrust, v_i, converged = solve_inflow(pv, u_a, v_a, w_r0, dw_r, theta_0, ground)
    return thrust, v_i, beta_1s + d_beta_1s * v_i, beta_1c + d_beta_1c * v_i, converged


@inline_kernel
def drag(pv, T, v_i, u, v, w, beta_1s, beta_1c):
    """Main-rotor drag torque Q [N m]; negative: the rotor turns clockwise from above. The report's
    (5.24), Q = -(A_Q |T|^1.5 + B_Q); with `rotor_torque = "power"` the power the shaft gives the
    rotor over Omega (docs/model.md 20),

        -Q Omega = T (v_i - w_r) + (sigma C_d0 / 8) rho A (Omega R)^3 (1 + 4.6 mu^2),

    induced and climb power (the thrust times the flow through the disc, w_r of (6.3) and the
    solved v_i) and profile power, mu = sqrt(u^2 + v^2) / (Omega R). (u, v, w) is the body's
    velocity relative to the air, (beta_1s, beta_1c) the tip-path plane. The engine drives the
    rotor through a freewheel (one-way clutch), so a rotor that the air drives (power < 0: a fast
    descent, autorotation) turns freely and puts no torque on the fuselage: its speed would rise,
    which the constant Omega of the model leaves out.
    """
    if pv[_POWER_TORQUE] == 0.0:
        magnitude = abs(T)
        return -(pv[_A_Q] * magnitude * math.sqrt(magnitude) + pv[_B_Q])
    w_r = w + (beta_1c + pv[_I_S]) * u - beta_1s * v  # (6.3)
    mu2 = (u * u + v * v) * pv[_INV_TIP_SPEED] * pv[_INV_TIP_SPEED]
    power = T * (v_i - w_r) + pv[_PROFILE_POWER] * (1.0 + 4.6 * mu2)
    return -max(power, 0.0) * pv[_INV_OMEGA]


@inline_kernel
def mix(pv, A_SP, B_SP, beta_CR1s, beta_CR1c):
    """Main-rotor cyclic (A_MR, B_MR) [rad] from swash plate and control rotor (6.10)-(6.11)."""
    return pv[_K_MR] * A_SP + pv[_K_CR] * beta_CR1s, pv[_K_MR] * B_SP - pv[_K_CR] * beta_CR1c


@inline_kernel
def wrench(pv, T, q_drag, u_ped, beta_1s, beta_1c, blade_element_t_tr):
    """(f_x, f_y, f_z, L, M, N, T_TR): the main rotor along the TPP normal (5.12), its drag
    torque `q_drag` (`drag`) along the same normal (5.28), the tail rotor (6.9), moments about
    the COG (5.29) and the hub spring's (section 15.2); FRD, no gravity.

    The report's tail rotor is an ideal yaw gyro: T_TR cancels the main rotor's yaw torque (its
    force's moment arm and its drag), so the net yaw torque is u_ped l_t, with the code's pedal
    sign (section 6). A blade-element tail rotor (section 15.4) pushes `blade_element_t_tr` instead.
    """
    sb1s, cb1s = math.sin(beta_1s), math.cos(beta_1s)
    sb1c, cb1c = math.sin(beta_1c), math.cos(beta_1c)
    f_x, f_y, f_z = -T * sb1c, T * sb1s, -T * cb1s * cb1c
    r_x, r_y, r_z = pv[_L_M], pv[_Y_M], -pv[_H_M]  # main-rotor hub
    t_x, t_z = -pv[_L_T], -pv[_H_T]  # tail-rotor hub (y = 0)
    yaw_main = r_x * f_y - r_y * f_x + q_drag * cb1s * cb1c  # what the ideal tail rotor cancels
    t_tr = yaw_main * pv[_INV_L_T] - u_ped if pv[_BLADE_ELEMENT_TAIL] == 0.0 else blade_element_t_tr
    L = r_y * f_z - r_z * f_y - t_z * t_tr + q_drag * sb1c
    M = r_z * f_x - r_x * f_z - q_drag * sb1s
    if pv[_K_BETA] != 0.0:  # the hub spring's moment follows the tilt of the tip-path plane
        L += pv[_K_BETA] * beta_1s
        M += pv[_K_BETA] * beta_1c
    return f_x, f_y + t_tr, f_z, L, M, yaw_main + t_x * t_tr, t_tr


@inline_kernel
def tail_rotor(pv, u, v, w, p, q, r, theta_t):
    """(T_TR [N] along +y_b, v_i of the tail rotor, converged): the blade-element tail rotor of
    section 15.4 at blade pitch `theta_t`, from (6.1)-(6.6) with its own inflow.

    It pushes towards -y_b for positive pitch (against the main rotor's torque), so the flow
    through its disc is the hub's velocity along +y_b, v - l_t r + h_t p: a yaw rate changes
    its thrust against the rate, which is the yaw damping the ideal tail rotor lacks. The
    rotor is symmetric: where the blades' pitch and the flow ask for thrust the other way,
    it is solved mirrored (T and v_i change sign with the inflow and the pitch). Its disc is
    lightly loaded, so h(v_i) has roots beyond w_b with the thrust reversed; the bracket ends
    at w_b, where the thrust vanishes.
    """
    l_t, h_t = pv[_L_T], pv[_H_T]
    inv_two_rho_a = 1.0 / (2.0 * pv[_RHO] * math.pi * pv[_R_T] * pv[_R_T])
    omega, radius = pv[_OMEGA_T], pv[_R_T]
    w_r = v - l_t * r + h_t * p
    side = 1.0 if w_r + (2.0 / 3.0) * omega * radius * theta_t >= 0.0 else -1.0
    w_r, theta_t = side * w_r, side * theta_t
    thrust, v_i, converged = rotor_inflow(
        pv[_TAIL_THRUST_CONSTANT], inv_two_rho_a, omega, radius, u - h_t * q, w + l_t * q, w_r, 0.0, theta_t,
        w_r + (2.0 / 3.0) * omega * radius * theta_t, 1.0,
    )
    return -side * thrust, side * v_i, converged


@inline_kernel
def gyro_rate(pv, r, r_fb):
    """d r_fb / dt of the yaw-rate gyro, r_fb' = (K_gyro r - r_fb) / T_gyro (section 15.4); the
    tail rotor flies at pitch u_ped - r_fb."""
    if pv[_K_GYRO] == 0.0:
        return 0.0
    return (pv[_K_GYRO] * r - r_fb) / pv[_T_GYRO]


@inline_kernel
def _surface(density, area, lift_slope, along, across):
    """Force of a flat plate (drag area `area`) with lift slope `lift_slope` across its face:
    -rho/2 area (lift_slope |along| + |across|) across (Heffley and Mnich, section 15.5)."""
    return -0.5 * density * area * (lift_slope * abs(along) + abs(across)) * across


@inline_kernel
def airframe(pv, u, v, w, p, q, r, v_i):
    """(f_x, f_y, f_z, L, M, N) of the fuselage, vertical fin and horizontal stabilizer about the
    COG, FRD (section 15.5): flat-plate drag of the air-relative velocity, the fuselage and the
    stabilizer in the main rotor's downwash v_i, the surfaces at their own points."""
    rho = pv[_RHO]
    w_air = w - v_i  # the body relative to the downwash
    speed = math.sqrt(u * u + v * v + w_air * w_air)
    f_x = -0.5 * rho * pv[_S_FX] * u * speed
    f_y = -0.5 * rho * pv[_S_FY] * v * speed
    f_z = -0.5 * rho * pv[_S_FZ] * w_air * speed
    l_vf, h_vf, l_hs, h_hs = pv[_L_VF], pv[_H_VF], pv[_L_HS], pv[_H_HS]
    y_fin = _surface(rho, pv[_S_VF], pv[_A_VF], u - h_vf * q, v - l_vf * r + h_vf * p)  # at (-l_vf, 0, -h_vf)
    z_stabilizer = _surface(rho, pv[_S_HS], pv[_A_HS], u - h_hs * q, w_air + l_hs * q)  # at (-l_hs, 0, -h_hs)
    return f_x, f_y + y_fin, f_z + z_stabilizer, h_vf * y_fin, l_hs * z_stabilizer, -l_vf * y_fin


@inline_kernel
def control_rotor_rates(pv, beta_CR1s, beta_CR1c, beta_CR1s_dot, beta_CR1c_dot, A_SP, B_SP, p, q, p_a, q_a, p_dot, q_dot):
    """Time derivatives of (beta_CR1s, beta_CR1c, beta_CR1s_dot, beta_CR1c_dot), docs/model.md 10.

    The flybar's multiblade flapping under swash-plate feathering A_SP cos Psi + B_SP sin Psi
    and body rates, derived in docs/model.md section 10 in place of the report's garbled
    (6.12)-(6.17); with g = gamma_e / 8:
        c'' = Omega^2 g (A_SP - s) - 2 Omega s' - g Omega c' - 2 Omega p + g Omega q_a + q'
        s'' = Omega^2 g (B_SP + c) + 2 Omega c' - g Omega s' - 2 Omega q - g Omega p_a - p'
    The gyroscopic and inertial terms take the body's rates over the earth (p, q) and their
    derivatives, the aerodynamic g Omega terms the rates relative to the air (p_a, q_a), section 16.

    The first-order control rotor (section 10.1, the report's Figure 7.4) drops c'' and s'': the
    rest of each balance, F_c and F_s, is then Omega (g c' + 2 s') and Omega (g s' - 2 c'), solved
    for c' and s'; the rate states are not flown (their rates are 0).
    """
    omega = pv[_OMEGA]
    g = pv[_GAMMA_E] / 8.0
    g_omega = g * omega
    if pv[_FIRST_ORDER_CR] != 0.0:
        forcing_c = g_omega * omega * (A_SP - beta_CR1s) - 2.0 * omega * p + g_omega * q_a + q_dot
        forcing_s = g_omega * omega * (B_SP + beta_CR1c) - 2.0 * omega * q - g_omega * p_a - p_dot
        scale = 1.0 / (omega * (g * g + 4.0))
        return (2.0 * forcing_c + g * forcing_s) * scale, (g * forcing_c - 2.0 * forcing_s) * scale, 0.0, 0.0
    c_ddot = (
        g_omega * omega * (A_SP - beta_CR1s) - 2.0 * omega * beta_CR1s_dot - g_omega * beta_CR1c_dot
        - 2.0 * omega * p + g_omega * q_a + q_dot
    )
    s_ddot = (
        g_omega * omega * (B_SP + beta_CR1c) + 2.0 * omega * beta_CR1c_dot - g_omega * beta_CR1s_dot
        - 2.0 * omega * q - g_omega * p_a - p_dot
    )
    return beta_CR1s_dot, beta_CR1c_dot, s_ddot, c_ddot


@inline_kernel
def rotor(pv, p, q, r, u_a, v_a, w_a, p_a, q_a, r_a, beta_CR1s, beta_CR1c, beta_1s, beta_1c, r_fb, u_lat, u_long, u_col, u_ped, height):
    """The whole rotor system at one instant: mixer -> thrust/inflow/flapping -> wrench.

    (p, q, r) are the body's rates over the earth, which the blades' gyroscopic terms and the yaw
    gyro feel; (u_a, v_a, w_a, p_a, q_a, r_a) its motion relative to the air, which the aerodynamics
    of the rotors and the airframe feel (the same numbers in still air). `height` is the main-rotor
    hub's over the ground [m] (inf: none), for the ground effect (`ground_effect`). Returns (f_x, f_y, f_z,
    L, M, N, T, v_i, beta_1s, beta_1c, A_MR, B_MR, T_TR, Q, d beta_1s/dt, d beta_1c/dt, d r_fb/dt,
    converged). With the report's algebraic flapping the states beta_1s, beta_1c are not read and
    their rates are 0; first-order flapping flies them (section 15.1).
    """
    A_MR, B_MR = mix(pv, u_lat, u_long, beta_CR1s, beta_CR1c)
    ground = ground_inflow_factor(pv, height)
    if pv[_FIRST_ORDER] == 0.0:
        T, v_i, b1s, b1c, converged = main_rotor(pv, p, q, u_a, v_a, w_a, p_a, q_a, A_MR, B_MR, u_col, ground)
        b1s_dot = b1c_dot = 0.0
    else:
        b1s, b1c = beta_1s, beta_1c
        T, v_i, converged = solve_inflow(pv, u_a, v_a, w_a + (b1c + pv[_I_S]) * u_a - b1s * v_a, 0.0, u_col, ground)  # (6.3)
        steady_1s, steady_1c = steady_flapping(pv, p, q, p_a, q_a, A_MR, B_MR, u_a, v_a, w_a, v_i, u_col)
        b1s_dot, b1c_dot = (steady_1s - b1s) / pv[_GAMMA_TAU], (steady_1c - b1c) / pv[_GAMMA_TAU]
    t_tr, r_fb_dot = 0.0, 0.0
    if pv[_BLADE_ELEMENT_TAIL] != 0.0:
        t_tr, _, tail_converged = tail_rotor(pv, u_a, v_a, w_a, p_a, q_a, r_a, u_ped - r_fb)
        converged = converged and tail_converged
        r_fb_dot = gyro_rate(pv, r, r_fb)  # the gyro senses the body's rotation over the earth
    q_drag = drag(pv, T, v_i, u_a, v_a, w_a, b1s, b1c)
    f_x, f_y, f_z, L, M, N, t_tr = wrench(pv, T, q_drag, u_ped, b1s, b1c, t_tr)
    if pv[_AIRFRAME] != 0.0:
        a_x, a_y, a_z, a_l, a_m, a_n = airframe(pv, u_a, v_a, w_a, p_a, q_a, r_a, v_i)
        f_x, f_y, f_z, L, M, N = f_x + a_x, f_y + a_y, f_z + a_z, L + a_l, M + a_m, N + a_n
    return f_x, f_y, f_z, L, M, N, T, v_i, b1s, b1c, A_MR, B_MR, t_tr, q_drag, b1s_dot, b1c_dot, r_fb_dot, converged


# --- the same physics with keyword arguments and a Params object, for Python callers -------------


def _air_rate(given: float | None, over_earth: float) -> float:
    """A rate relative to the air: as given, or where none is given (still air) the rate over the earth."""
    return over_earth if given is None else given


def _not_converged(where: str, **arguments: float) -> RotorConvergenceError:
    values = ", ".join(f"{name}={float(value):.6g}" for name, value in arguments.items())
    return RotorConvergenceError(f"{where} did not converge in {_MAX_ITERATIONS} iterations at {values}")


def main_rotor_flapping(
    params: Params, *, p: float, q: float, A_MR: float, B_MR: float,
    u: float, v: float, w: float, v_i: float, theta_0: float, p_a: float | None = None, q_a: float | None = None,
) -> tuple[float, float]:
    """(beta_1s, beta_1c) [rad], (6.18)-(6.19): `flapping`. (p, q) are the body's rates over the
    earth, (u, v, w) and (p_a, q_a) its motion relative to the air (default: still air, p_a = p, q_a = q)."""
    return flapping(params.vector, p, q, _air_rate(p_a, p), _air_rate(q_a, q), A_MR, B_MR, u, v, w, v_i, theta_0)


def ground_effect_factor(params: Params, height: float) -> float:
    """Cheeseman and Bennett's k at a hub `height` [m] over the ground: `ground_effect`."""
    return ground_effect(params.vector, float(height))


def thrust_inflow(
    params: Params, *, u: float, v: float, w: float, beta_1s: float, beta_1c: float, theta_0: float, height: float = math.inf,
) -> tuple[float, float]:
    """(T [N], v_i [m/s]) for a given tip-path plane, (6.1)-(6.7) solved to convergence, with the hub
    `height` [m] over the ground (default: none) for the ground effect."""
    w_r = w + (beta_1c + params.i_s) * u - beta_1s * v  # (6.3)
    ground = ground_inflow_factor(params.vector, float(height))
    thrust, v_i, converged = solve_inflow(params.vector, u, v, w_r, 0.0, theta_0, ground)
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
    A_MR: float, B_MR: float, theta_0: float, p_a: float | None = None, q_a: float | None = None,
) -> MainRotor:
    """Thrust, inflow and flapping solved together: `main_rotor`; the rates as in `main_rotor_flapping`."""
    *solution, converged = main_rotor(params.vector, p, q, u, v, w, _air_rate(p_a, p), _air_rate(q_a, q), A_MR, B_MR, theta_0, 1.0)
    if not converged:
        raise _not_converged("thrust/inflow/flapping", u=u, v=v, w=w, p=p, q=q, A_MR=A_MR, B_MR=B_MR, theta_0=theta_0)
    return MainRotor(*solution)


def main_rotor_drag(
    params: Params, T: float, *, v_i: float | None = None, u: float = 0.0, v: float = 0.0, w: float = 0.0,
    beta_1s: float = 0.0, beta_1c: float = 0.0,
) -> float:
    """Main-rotor drag torque Q [N m]: `drag`. The report's (5.24) depends on T alone; the rotor's
    power (`rotor_torque = "power"`) also on the induced velocity `v_i` [m/s], which it needs, and on
    the body's velocity (u, v, w) relative to the air and the tip-path plane (default: at rest, level)."""
    if v_i is None:
        if params.rotor_torque == "power":
            raise InputError(f"{params.label} takes the rotor's torque from its power: give the induced velocity v_i")
        v_i = math.nan
    return drag(params.vector, T, v_i, u, v, w, beta_1s, beta_1c)


def mixer(params: Params, *, A_SP: float, B_SP: float, beta_CR1s: float, beta_CR1c: float) -> tuple[float, float]:
    """Main-rotor cyclic (A_MR, B_MR) [rad] (6.10)-(6.11): `mix`."""
    return mix(params.vector, A_SP, B_SP, beta_CR1s, beta_CR1c)


def _ideal_tail_rotor(params: Params) -> None:
    if params.blade_element_tail_rotor:
        raise InputError(f"{params.label} has a blade-element tail rotor; this function models the report's ideal one: "
                         "use evaluate_rotor")


def tail_rotor_thrust(
    params: Params, *, T: float, beta_1s: float, beta_1c: float, u_ped: float,
    v_i: float | None = None, u: float = 0.0, v: float = 0.0, w: float = 0.0,
) -> float:
    """The ideal tail rotor's force T_TR [N] along +y_b (6.9): `wrench`, with the drag torque of
    `main_rotor_drag` at v_i and (u, v, w)."""
    _ideal_tail_rotor(params)
    q_drag = main_rotor_drag(params, T, v_i=v_i, u=u, v=v, w=w, beta_1s=beta_1s, beta_1c=beta_1c)
    return wrench(params.vector, T, q_drag, u_ped, beta_1s, beta_1c, math.nan)[6]


def rotor_wrench(
    params: Params, *, T: float, u_ped: float, beta_1s: float, beta_1c: float,
    v_i: float | None = None, u: float = 0.0, v: float = 0.0, w: float = 0.0,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Main and ideal tail rotor's force and torque about the COG in FRD (5.12), (5.28), (5.29);
    no gravity, no airframe: `wrench`, with the drag torque of `main_rotor_drag` at v_i and (u, v, w)."""
    _ideal_tail_rotor(params)
    q_drag = main_rotor_drag(params, T, v_i=v_i, u=u, v=v, w=w, beta_1s=beta_1s, beta_1c=beta_1c)
    f_x, f_y, f_z, L, M, N, _ = wrench(params.vector, T, q_drag, u_ped, beta_1s, beta_1c, math.nan)
    return (f_x, f_y, f_z), (L, M, N)


def control_rotor_derivatives(
    params: Params, *, beta_CR1s: float, beta_CR1c: float, beta_CR1s_dot: float, beta_CR1c_dot: float,
    A_SP: float, B_SP: float, p: float, q: float, p_dot: float, q_dot: float,
    p_a: float | None = None, q_a: float | None = None,
) -> tuple[float, float, float, float]:
    """d/dt of the four control-rotor states, docs/model.md 10: `control_rotor_rates`. (p, q) and
    (p_dot, q_dot) are the body's rates over the earth and their derivatives, (p_a, q_a) its rates
    relative to the air (default: still air)."""
    return control_rotor_rates(
        params.vector, beta_CR1s, beta_CR1c, beta_CR1s_dot, beta_CR1c_dot, A_SP, B_SP, p, q, _air_rate(p_a, p), _air_rate(q_a, q),
        p_dot, q_dot,
    )


class RotorOutput(NamedTuple):
    force: tuple[float, float, float]  # N, FRD, rotors and airframe
    torque: tuple[float, float, float]  # N m, FRD, about the COG
    main_rotor: MainRotor
    A_MR: float  # rad, mixed cyclic
    B_MR: float  # rad
    T_TR: float  # N, tail-rotor force along +y_b
    Q: float  # N m, main-rotor drag torque
    rates: tuple[float, float, float]  # d/dt of beta_1s, beta_1c, r_fb (0 where they are not states)


def evaluate_rotor(
    params: Params, *, u: float, v: float, w: float, p: float, q: float, r: float,
    beta_CR1s: float, beta_CR1c: float, beta_1s: float, beta_1c: float, r_fb: float,
    u_lat: float, u_long: float, u_col: float, u_ped: float,
    p_a: float | None = None, q_a: float | None = None, r_a: float | None = None, height: float = math.inf,
) -> RotorOutput:
    """The whole rotor system at one instant: `rotor`. (u, v, w) is the body's velocity relative to
    the air, (p, q, r) its rates over the earth and (p_a, q_a, r_a) relative to the air (default:
    still air, the same rates); `height` the hub's over the ground [m] (default: none)."""
    p_a, q_a, r_a = _air_rate(p_a, p), _air_rate(q_a, q), _air_rate(r_a, r)
    out = rotor(params.vector, p, q, r, u, v, w, p_a, q_a, r_a, beta_CR1s, beta_CR1c, beta_1s, beta_1c, r_fb, u_lat, u_long, u_col, u_ped,
                float(height))
    if not out[-1]:
        raise _not_converged("thrust/inflow/flapping", u=u, v=v, w=w, p=p, q=q, u_col=u_col)
    return RotorOutput(out[0:3], out[3:6], MainRotor(*out[6:10]), *out[10:14], out[14:17])
