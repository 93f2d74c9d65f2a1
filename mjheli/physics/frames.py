"""Rotations between the earth frame, the body frame and MuJoCo's frames (docs/model.md section 1).

Report frames: earth/spatial frame NED (z down), body frame FRD, 3-2-1 Euler angles with
``R_bs = Cx(phi) Cy(theta) Cz(psi)`` (4.4)-(4.8). MuJoCo's world is the earth frame turned
180 deg about x (x, -y, -z) and its body frame is FLU; both turns are the same matrix
``T = diag(1, -1, -1)``, so ``R_mj = T R_sb T`` and vectors map by negating y and z.

Rotation matrices are tuples of 9 floats in row-major order. The functions are compiled
kernels (`mjheli.physics.compiled`): the plants' kernels call them on the per-step path, and Python
callers get the same code.
"""

from __future__ import annotations

import math

import numpy as np

from mjheli.physics.compiled import inline_kernel


@inline_kernel
def body_to_earth(phi: float, theta: float, psi: float) -> tuple[float, ...]:
    """R_sb(phi, theta, psi): body FRD vector -> earth NED vector (4.8), row-major."""
    return body_to_earth_of(math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta), math.sin(psi), math.cos(psi))


@inline_kernel
def body_to_earth_of(sf: float, cf: float, st: float, ct: float, sp: float, cp: float) -> tuple[float, ...]:
    """R_sb from the sines and cosines of phi, theta, psi (for kernels that have them already)."""
    return (
        ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp,
        ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp,
        -st, sf * ct, cf * ct,
    )


@inline_kernel
def transposed(m: tuple[float, ...]) -> tuple[float, ...]:
    """The transpose of a row-major 3x3 tuple: the inverse of a rotation."""
    return m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]


@inline_kernel
def rotate(matrix: tuple[float, ...], x: float, y: float, z: float) -> tuple[float, float, float]:
    """matrix @ (x, y, z) for a row-major 3x3 tuple."""
    m = matrix
    return (
        m[0] * x + m[1] * y + m[2] * z,
        m[3] * x + m[4] * y + m[5] * z,
        m[6] * x + m[7] * y + m[8] * z,
    )


def matrix_to_euler(matrix) -> tuple[float, float, float]:
    """(phi, theta, psi) of a body-to-earth matrix R_sb; theta in [-pi/2, pi/2]."""
    m = np.asarray(matrix, dtype=float).reshape(3, 3)
    theta = -math.asin(max(-1.0, min(1.0, m[2, 0])))
    phi = math.atan2(m[2, 1], m[2, 2])
    psi = math.atan2(m[1, 0], m[0, 0])
    return phi, theta, psi


@inline_kernel
def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of R_sb: body FRD -> earth NED."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return (
        cp * ct * cf + sp * st * sf,
        cp * ct * sf - sp * st * cf,
        cp * st * cf + sp * ct * sf,
        sp * ct * cf - cp * st * sf,
    )


@inline_kernel
def quaternion_to_euler(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    """(phi, theta, psi) of a unit quaternion (w, x, y, z) of R_sb."""
    phi = math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
    theta = math.asin(max(-1.0, min(1.0, 2 * (qw * qy - qz * qx))))
    psi = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return phi, theta, psi


@inline_kernel
def quaternion_ned_to_mujoco(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float, float]:
    """Quaternion of T R T for the 180 deg turn T about x: FRD->NED becomes FLU->MuJoCo world.

    The map is an involution, so it also converts MuJoCo's body quaternion back to R_sb."""
    return qw, qx, -qy, -qz


@inline_kernel
def wrapped_angle(angle):
    """An angle (or an array of them) [rad] in [-pi, pi): the short way round."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@inline_kernel
def flip_yz(x: float, y: float, z: float) -> tuple[float, float, float]:
    """A vector between NED and MuJoCo's world, or between FRD and FLU: negate y and z."""
    return x, -y, -z
