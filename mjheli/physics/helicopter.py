"""What both plants share: the rotor wrench on the body and the control rotor's dynamics.

The plants differ only in how they integrate the rigid body (hand-written Euler angles
with RK4, or MuJoCo's quaternion free joint); everything the rotors do comes from here.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from mjheli.errors import RotorConvergenceError
from mjheli.physics.compiled import inline_kernel
from mjheli.physics.frames import rotate
from mjheli.physics.params import Params
from mjheli.physics.rigid_body import euler_equations
from mjheli.physics.rotor import MainRotor, RotorOutput, control_rotor_rates, rotor
from mjheli.physics.state import N_ROTOR_STATES


@inline_kernel
def air_relative(to_body, wind, u, v, w, p, q, r):
    """The body's motion (u, v, w, p, q, r; FRD) relative to the air of `wind` (6: its NED velocity,
    then its NED angular velocity), with `to_body` the row-major earth-to-body rotation."""
    x, y, z = rotate(to_body, wind[0], wind[1], wind[2])
    p_w, q_w, r_w = rotate(to_body, wind[3], wind[4], wind[5])
    return u - x, v - y, w - z, p - p_w, q - q_w, r - r_w


@inline_kernel
def still(wind):
    """True where `wind` is all zeros: the plants then skip its arithmetic, so flights in still
    air stay bit for bit what they were before wind existed."""
    return wind[0] == 0.0 and wind[1] == 0.0 and wind[2] == 0.0 and wind[3] == 0.0 and wind[4] == 0.0 and wind[5] == 0.0


@inline_kernel
def rotor_and_flybar(pv, u, v, w, p, q, r, u_a, v_a, w_a, p_a, q_a, r_a, rotor_states, u_lat, u_long, u_col, u_ped, height, rates):
    """Rotor wrench and the derivatives of the rotor states at one instant, FRD.

    (u, v, w, p, q, r) is the body's motion over the earth, (u_a, ..., r_a) its motion relative to
    the air (the same numbers in still air): the aerodynamics of the rotors, the flybar and the
    airframe feel the second (their forces come from the air's flow over them); the rigid body,
    the gyroscopic and inertial terms of the blades and the flybar, and the yaw gyro the first
    (docs/model.md section 16). `rotor_states` are the seven of `mjheli.physics.state.ROTOR_STATES`
    (flybar, main-rotor tip-path plane, gyro); their time derivatives go to `rates`. `height` is the
    main-rotor hub's over the ground [m] (inf: no ground), for the ground effect. Returns
    (f_x, f_y, f_z, L, M, N, converged, and the rotor's T, v_i, beta_1s, beta_1c, A_MR, B_MR, T_TR,
    Q). The control rotor feels the body's angular acceleration, Euler's equations (4.27) under
    the rotor torque: the same p', q' that either plant's rigid body then follows.
    """
    s, c, s_dot, c_dot = rotor_states[0], rotor_states[1], rotor_states[2], rotor_states[3]
    f_x, f_y, f_z, L, M, N, T, v_i, b1s, b1c, A_MR, B_MR, t_tr, q_drag, b1s_dot, b1c_dot, r_fb_dot, converged = rotor(
        pv, p, q, r, u_a, v_a, w_a, p_a, q_a, r_a, s, c, rotor_states[4], rotor_states[5], rotor_states[6], u_lat, u_long, u_col, u_ped,
        height,
    )
    p_dot, q_dot, _ = euler_equations(pv, p, q, r, L, M, N)
    rates[0], rates[1], rates[2], rates[3] = control_rotor_rates(pv, s, c, s_dot, c_dot, u_lat, u_long, p, q, p_a, q_a, p_dot, q_dot)
    rates[4], rates[5], rates[6] = b1s_dot, b1c_dot, r_fb_dot
    return f_x, f_y, f_z, L, M, N, converged, T, v_i, b1s, b1c, A_MR, B_MR, t_tr, q_drag


class RotorStep(NamedTuple):
    rotor: RotorOutput  # forces, torques and the main-rotor solution
    rates: np.ndarray  # d/dt of the seven rotor states (ROTOR_STATES)


def rotor_step(params: Params, body, rotor_states, inputs, air=None, height: float = math.inf) -> RotorStep:
    """`rotor_and_flybar` for Python callers: body = (u, v, w, p, q, r) in FRD; rotor_states = the
    seven of `mjheli.physics.state.ROTOR_STATES`; inputs = (u_lat, u_long, u_col, u_ped); air = the body's
    motion relative to the air, (u_a, v_a, w_a, p_a, q_a, r_a) (default: still air, `body`); height =
    the main-rotor hub's over the ground [m] (default: no ground)."""
    rates = np.empty(N_ROTOR_STATES)
    states = np.array(rotor_states, dtype=float)
    body = tuple(map(float, body))
    air = body if air is None else tuple(map(float, air))
    out = rotor_and_flybar(params.vector, *body, *air, states, *map(float, inputs), float(height), rates)
    if not out[6]:
        raise RotorConvergenceError(f"thrust/inflow/flapping did not converge at body {tuple(body)}, inputs {tuple(inputs)}")
    rotor_output = RotorOutput(out[0:3], out[3:6], MainRotor(*out[7:11]), *out[11:15], tuple(rates[4:]))
    return RotorStep(rotor_output, rates)
