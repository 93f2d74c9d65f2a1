"""The rigid-body equations (4.24)-(4.28), docs/model.md section 3: FRD body, NED earth, 3-2-1 Euler."""

from __future__ import annotations

import math

from .errors import EulerSingularityError
from .frames import body_to_earth, rotate
from .params import Params

# |cos(theta)| below this is treated as the 3-2-1 singularity (|theta| within ~1e-6 rad of pi/2).
COS_THETA_MIN = 1e-6


def gravity_body(params: Params, phi: float, theta: float) -> tuple[float, float, float]:
    """Weight in the body frame, m g (-sin theta, sin phi cos theta, cos phi cos theta) (5.9)."""
    mg = params.m * params.g
    ct = math.cos(theta)
    return -mg * math.sin(theta), mg * math.sin(phi) * ct, mg * math.cos(phi) * ct


def angular_acceleration(
    params: Params, p: float, q: float, r: float, L: float, M: float, N: float
) -> tuple[float, float, float]:
    """Euler's equations for principal axes (4.27): (p', q', r')."""
    return (
        ((params.I_yy - params.I_zz) * q * r + L) / params.I_xx,
        ((params.I_zz - params.I_xx) * p * r + M) / params.I_yy,
        ((params.I_xx - params.I_yy) * p * q + N) / params.I_zz,
    )


def euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """(phi', theta', psi') from body rates (4.26); raises at the |theta| = pi/2 singularity."""
    ct = math.cos(theta)
    if abs(ct) < COS_THETA_MIN:
        raise EulerSingularityError(
            f"theta = {theta!r} rad is at the 3-2-1 Euler singularity (cos(theta) = {ct:.3g}): "
            "the Euler-angle reference model cannot represent this attitude; the MuJoCo plant can"
        )
    sf, cf = math.sin(phi), math.cos(phi)
    tt = math.sin(theta) / ct
    return p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct


def rigid_body_derivatives(
    params: Params, state12, force: tuple[float, float, float], torque: tuple[float, float, float]
) -> tuple[float, ...]:
    """d/dt of (x, y, z, u, v, w, phi, theta, psi, p, q, r) under `force` + gravity and `torque`.

    (4.25) u' = f_x/m - q w + r v (and cyclic), (4.26) Euler rates, (4.27) Euler's
    equations, and the earth-frame velocity R_sb (u, v, w).
    """
    _, _, _, u, v, w, phi, theta, psi, p, q, r = state12
    g_x, g_y, g_z = gravity_body(params, phi, theta)
    inv_m = 1.0 / params.m
    x_dot, y_dot, z_dot = rotate(body_to_earth(phi, theta, psi), u, v, w)
    return (
        x_dot, y_dot, z_dot,
        (force[0] + g_x) * inv_m - q * w + r * v,
        (force[1] + g_y) * inv_m + p * w - r * u,
        (force[2] + g_z) * inv_m - p * v + q * u,
        *euler_rates(phi, theta, p, q, r),
        *angular_acceleration(params, p, q, r, *torque),
    )
