"""The state of `mjheli.physics.state` and MuJoCo's qpos (7), qvel (6) of the free body and act (the rotor states).

MuJoCo's world is NED turned 180 deg about x and its body frame FLU (docs/model.md section 1):
vectors change by negating y and z, and the free joint's linear qvel is world-frame velocity.
Kernels, so that the plant and the MuJoCo batch convert with the same code.
"""

from __future__ import annotations

from mjheli.physics.compiled import inline_kernel
from mjheli.physics.frames import (
    body_to_earth,
    euler_to_quaternion,
    flip_yz,
    quaternion_ned_to_mujoco,
    quaternion_to_euler,
    rotate,
    transposed,
)
from mjheli.physics.state import BETA_CR1S, N_ROTOR_STATES


@inline_kernel
def quaternion_matrix(qw, qx, qy, qz):
    """Row-major rotation matrix of a unit quaternion, in the form of MuJoCo's mju_quat2Mat."""
    q00, q01, q02, q03 = qw * qw, qw * qx, qw * qy, qw * qz
    q11, q12, q13 = qx * qx, qx * qy, qx * qz
    q22, q23, q33 = qy * qy, qy * qz, qz * qz
    return (
        q00 + q11 - q22 - q33, 2.0 * (q12 - q03), 2.0 * (q13 + q02),
        2.0 * (q12 + q03), q00 - q11 + q22 - q33, 2.0 * (q23 - q01),
        2.0 * (q13 - q02), 2.0 * (q23 + q01), q00 - q11 - q22 + q33,
    )


@inline_kernel
def from_mujoco(qpos, qvel, act, out):
    """Writes the state (NED position, FRD velocity, Euler angles, FRD rates, rotor states) into `out`."""
    m = quaternion_matrix(qpos[3], qpos[4], qpos[5], qpos[6])  # FLU -> MuJoCo world
    out[0], out[1], out[2] = flip_yz(qpos[0], qpos[1], qpos[2])
    x, y, z = rotate(transposed(m), qvel[0], qvel[1], qvel[2])
    out[3], out[4], out[5] = flip_yz(x, y, z)
    qw, qx, qy, qz = quaternion_ned_to_mujoco(qpos[3], qpos[4], qpos[5], qpos[6])
    out[6], out[7], out[8] = quaternion_to_euler(qw, qx, qy, qz)
    out[9], out[10], out[11] = flip_yz(qvel[3], qvel[4], qvel[5])
    for i in range(N_ROTOR_STATES):
        out[BETA_CR1S + i] = act[i]


@inline_kernel
def to_mujoco(state, qpos, qvel, act):
    """Writes a state into MuJoCo's qpos, qvel and act of the free body."""
    phi, theta, psi = state[6], state[7], state[8]
    qpos[0], qpos[1], qpos[2] = flip_yz(state[0], state[1], state[2])
    qw, qx, qy, qz = euler_to_quaternion(phi, theta, psi)
    qpos[3], qpos[4], qpos[5], qpos[6] = quaternion_ned_to_mujoco(qw, qx, qy, qz)
    x, y, z = rotate(body_to_earth(phi, theta, psi), state[3], state[4], state[5])
    qvel[0], qvel[1], qvel[2] = flip_yz(x, y, z)
    qvel[3], qvel[4], qvel[5] = flip_yz(state[9], state[10], state[11])
    for i in range(N_ROTOR_STATES):
        act[i] = state[BETA_CR1S + i]
