"""The rigid-body equations (4.25)-(4.27), docs/model.md section 3: FRD body, NED earth, 3-2-1 Euler.

Compiled kernels on the parameter vector (`Params.vector`), and the same functions for Python
callers with a `Params` object.
"""

from __future__ import annotations

import math

import numpy as np

from mjheli.errors import EulerSingularityError
from mjheli.physics.compiled import inline_kernel
from mjheli.physics.frames import body_to_earth_of, rotate
from mjheli.physics.params import PARAM_INDEX, Params

# |cos(theta)| below this is the 3-2-1 singularity itself (|theta| within ~1e-6 rad of pi/2):
# the Euler rates are not defined there. How close the reference model may come is its own limit.
COS_THETA_MIN = 1e-6

_M, _G = PARAM_INDEX["m"], PARAM_INDEX["g"]
_I_XX, _I_YY, _I_ZZ = PARAM_INDEX["I_xx"], PARAM_INDEX["I_yy"], PARAM_INDEX["I_zz"]
_INV_M, _INV_I_XX, _INV_I_YY, _INV_I_ZZ = (PARAM_INDEX[name] for name in ("inv_m", "inv_I_xx", "inv_I_yy", "inv_I_zz"))


@inline_kernel
def weight_in_body(pv, phi, theta):
    """Weight in the body frame, m g (-sin theta, sin phi cos theta, cos phi cos theta) (5.9)."""
    return weight_of(pv, math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta))


@inline_kernel
def weight_of(pv, sf, cf, st, ct):
    """`weight_in_body` from the sines and cosines of phi and theta."""
    mg = pv[_M] * pv[_G]
    return -mg * st, mg * sf * ct, mg * cf * ct


@inline_kernel
def euler_equations(pv, p, q, r, L, M, N):
    """Euler's equations for principal axes (4.27): (p', q', r')."""
    return (
        ((pv[_I_YY] - pv[_I_ZZ]) * q * r + L) * pv[_INV_I_XX],
        ((pv[_I_ZZ] - pv[_I_XX]) * p * r + M) * pv[_INV_I_YY],
        ((pv[_I_XX] - pv[_I_YY]) * p * q + N) * pv[_INV_I_ZZ],
    )


@inline_kernel
def euler_kinematics(phi, theta, p, q, r):
    """(phi', theta', psi') from body rates (4.26); not defined where cos(theta) = 0."""
    return euler_kinematics_of(math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta), p, q, r)


@inline_kernel
def euler_kinematics_of(sf, cf, st, ct, p, q, r):
    """`euler_kinematics` from the sines and cosines of phi and theta."""
    tt = st / ct
    return p + sf * tt * q + cf * tt * r, cf * q - sf * r, (sf * q + cf * r) / ct


@inline_kernel
def body_derivatives(pv, s, f_x, f_y, f_z, L, M, N, out):
    """Writes d/dt of (x, y, z, u, v, w, phi, theta, psi, p, q, r) of the state `s` into out[0:12],
    under the force (f_x, f_y, f_z) + gravity and the torque (L, M, N).

    (4.25) u' = f_x/m - q w + r v (and cyclic), (4.26) Euler rates, (4.27) Euler's equations,
    and the earth-frame velocity R_sb (u, v, w).
    """
    u, v, w, p, q, r = s[3], s[4], s[5], s[9], s[10], s[11]
    sf, cf, st, ct, sp, cp = math.sin(s[6]), math.cos(s[6]), math.sin(s[7]), math.cos(s[7]), math.sin(s[8]), math.cos(s[8])
    g_x, g_y, g_z = weight_of(pv, sf, cf, st, ct)
    inv_m = pv[_INV_M]
    out[0], out[1], out[2] = rotate(body_to_earth_of(sf, cf, st, ct, sp, cp), u, v, w)
    out[3] = (f_x + g_x) * inv_m - q * w + r * v
    out[4] = (f_y + g_y) * inv_m + p * w - r * u
    out[5] = (f_z + g_z) * inv_m - p * v + q * u
    out[6], out[7], out[8] = euler_kinematics_of(sf, cf, st, ct, p, q, r)
    out[9], out[10], out[11] = euler_equations(pv, p, q, r, L, M, N)


# --- the same equations for Python callers ------------------------------------------------------


def gravity_body(params: Params, phi: float, theta: float) -> tuple[float, float, float]:
    """Weight in the body frame (5.9): `weight_in_body`."""
    return weight_in_body(params.vector, phi, theta)


def angular_acceleration(params: Params, p: float, q: float, r: float, L: float, M: float, N: float) -> tuple[float, float, float]:
    """Euler's equations (4.27): `euler_equations`."""
    return euler_equations(params.vector, p, q, r, L, M, N)


def check_euler_angles(theta: float) -> None:
    """Raise `EulerSingularityError` at the 3-2-1 singularity |cos theta| < COS_THETA_MIN."""
    ct = math.cos(theta)
    if abs(ct) < COS_THETA_MIN:
        raise EulerSingularityError(
            f"theta = {theta!r} rad is at the 3-2-1 Euler singularity (cos(theta) = {ct:.3g}): "
            "the Euler-angle reference model cannot represent this attitude; the MuJoCo plant can"
        )


def euler_rates(phi: float, theta: float, p: float, q: float, r: float) -> tuple[float, float, float]:
    """(phi', theta', psi') from body rates (4.26); raises at the |theta| = pi/2 singularity."""
    check_euler_angles(theta)
    return euler_kinematics(phi, theta, p, q, r)


def rigid_body_derivatives(params: Params, state12, force, torque) -> tuple[float, ...]:
    """d/dt of (x, y, z, u, v, w, phi, theta, psi, p, q, r) under `force` + gravity and `torque`:
    `body_derivatives`."""
    state = np.asarray(state12, dtype=np.float64)
    check_euler_angles(float(state[7]))
    out = np.empty(12)
    body_derivatives(params.vector, state, *map(float, force), *map(float, torque), out)
    return tuple(out.tolist())
