"""What both plants share: the rotor wrench on the body and the control rotor's dynamics.

The plants differ only in how they integrate the rigid body (hand-written Euler angles
with RK4, or MuJoCo's quaternion free joint); everything the rotors do comes from here.
"""

from __future__ import annotations

from typing import NamedTuple

from .params import Params
from .rigid_body import angular_acceleration
from .rotor import RotorOutput, control_rotor_derivatives, evaluate_rotor


class RotorStep(NamedTuple):
    rotor: RotorOutput  # forces, torques and the main-rotor solution
    control_rotor_rates: tuple[float, float, float, float]  # d/dt of the four control-rotor states


def rotor_step(params: Params, body, control_rotor, inputs) -> RotorStep:
    """Rotor wrench and control-rotor derivatives at one instant.

    body = (u, v, w, p, q, r) in FRD; control_rotor = (beta_CR1s, beta_CR1c, beta_CR1s_dot,
    beta_CR1c_dot); inputs = (u_lat, u_long, u_col, u_ped). The control rotor feels the body's
    angular acceleration, which is Euler's equations (4.27) under the rotor torque: the
    same p', q' that either plant's rigid body then follows.
    """
    u, v, w, p, q, r = body
    s, c, s_dot, c_dot = control_rotor
    u_lat, u_long, u_col, u_ped = inputs
    out = evaluate_rotor(
        params, u=u, v=v, w=w, p=p, q=q, beta_CR1s=s, beta_CR1c=c,
        u_lat=u_lat, u_long=u_long, u_col=u_col, u_ped=u_ped,
    )
    p_dot, q_dot, _ = angular_acceleration(params, p, q, r, *out.torque)
    rates = control_rotor_derivatives(
        params, beta_CR1s=s, beta_CR1c=c, beta_CR1s_dot=s_dot, beta_CR1c_dot=c_dot,
        A_SP=u_lat, B_SP=u_long, p=p, q=q, p_dot=p_dot, q_dot=q_dot,
    )
    return RotorStep(out, rates)
