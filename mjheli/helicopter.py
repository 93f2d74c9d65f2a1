"""What both plants share: the rotor wrench on the body and the control rotor's dynamics.

The plants differ only in how they integrate the rigid body (hand-written Euler angles
with RK4, or MuJoCo's quaternion free joint); everything the rotors do comes from here.
"""

from __future__ import annotations

from typing import NamedTuple

from .compiled import inline_kernel
from .errors import RotorConvergenceError
from .params import Params
from .rigid_body import euler_equations
from .rotor import MainRotor, RotorOutput, control_rotor_rates, rotor


@inline_kernel
def rotor_and_flybar(pv, u, v, w, p, q, r, s, c, s_dot, c_dot, u_lat, u_long, u_col, u_ped):
    """Rotor wrench and control-rotor derivatives at one instant, FRD.

    Returns (f_x, f_y, f_z, L, M, N, d/dt of the four control-rotor states, converged, and the
    rotor's T, v_i, beta_1s, beta_1c, A_MR, B_MR, T_TR, Q). The control rotor feels the body's
    angular acceleration, Euler's equations (4.27) under the rotor torque: the same p', q' that
    either plant's rigid body then follows.
    """
    f_x, f_y, f_z, L, M, N, T, v_i, b1s, b1c, A_MR, B_MR, t_tr, q_drag, converged = rotor(
        pv, u, v, w, p, q, s, c, u_lat, u_long, u_col, u_ped
    )
    p_dot, q_dot, _ = euler_equations(pv, p, q, r, L, M, N)
    ds, dc, ds_dot, dc_dot = control_rotor_rates(pv, s, c, s_dot, c_dot, u_lat, u_long, p, q, p_dot, q_dot)
    return f_x, f_y, f_z, L, M, N, ds, dc, ds_dot, dc_dot, converged, T, v_i, b1s, b1c, A_MR, B_MR, t_tr, q_drag


class RotorStep(NamedTuple):
    rotor: RotorOutput  # forces, torques and the main-rotor solution
    control_rotor_rates: tuple[float, float, float, float]  # d/dt of the four control-rotor states


def rotor_step(params: Params, body, control_rotor, inputs) -> RotorStep:
    """`rotor_and_flybar` for Python callers: body = (u, v, w, p, q, r) in FRD; control_rotor =
    (beta_CR1s, beta_CR1c, beta_CR1s_dot, beta_CR1c_dot); inputs = (u_lat, u_long, u_col, u_ped)."""
    out = rotor_and_flybar(params.vector, *map(float, body), *map(float, control_rotor), *map(float, inputs))
    if not out[10]:
        raise RotorConvergenceError(f"thrust/inflow/flapping did not converge at body {tuple(body)}, inputs {tuple(inputs)}")
    rotor_output = RotorOutput(out[0:3], out[3:6], MainRotor(*out[11:15]), *out[15:19])
    return RotorStep(rotor_output, out[6:10])
