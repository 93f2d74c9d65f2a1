"""The rotor in MuJoCo's frames: the kernel both of the plant's control callbacks run.

The Python callback (`mjheli.plants.mujoco`) and the native one (`mjheli.plants.native`) call `mujoco_stage`
on the same arrays of MjData, so the two paths are one source.
"""

from __future__ import annotations

import math

from mjheli.physics.compiled import inline_kernel, kernel
from mjheli.physics.frames import flip_yz, rotate, transposed
from mjheli.physics.helicopter import air_relative, rotor_and_flybar, still
from mjheli.physics.params import PARAM_INDEX

_L_M, _Y_M, _H_M = PARAM_INDEX["l_m"], PARAM_INDEX["y_m"], PARAM_INDEX["h_m"]


@inline_kernel
def hub_height(pv, ground, qpos, xmat):
    """The main-rotor hub's height [m] over a ground at NED z `ground` (inf: none): the hub sits at
    FLU (l_m, -y_m, h_m) from the COG, MuJoCo's world z is up and the NED z is its negative."""
    if ground == math.inf:
        return math.inf
    return ground + qpos[2] + xmat[6] * pv[_L_M] - xmat[7] * pv[_Y_M] + xmat[8] * pv[_H_M]


@kernel
def mujoco_stage(pv, qpos, qvel, xmat, act, pilot, wind, ground, xfrc, rates):
    """One RK4 stage's rotor in MuJoCo's frames: reads the free joint's qpos and qvel (world linear,
    FLU angular), the body's xmat (FLU -> world), the rotor states `act`, the pilot inputs, the
    `wind` (6: NED velocity and angular velocity of the air) and the `ground`'s NED z (inf: none);
    writes the world-frame wrench at the COM to `xfrc` and the rotor states' derivatives to `rates`.
    Returns whether the rotor solve converged."""
    R = (xmat[0], xmat[1], xmat[2], xmat[3], xmat[4], xmat[5], xmat[6], xmat[7], xmat[8])
    R_t = transposed(R)
    x, y, z = rotate(R_t, qvel[0], qvel[1], qvel[2])
    u, v, w = flip_yz(x, y, z)
    p, q, r = flip_yz(qvel[3], qvel[4], qvel[5])
    u_a, v_a, w_a, p_a, q_a, r_a = u, v, w, p, q, r
    if not still(wind):
        # NED -> MuJoCo world -> FLU body -> FRD body: earth-to-body is T R_t T, T = diag(1, -1, -1)
        to_body = (R_t[0], -R_t[1], -R_t[2], -R_t[3], R_t[4], R_t[5], -R_t[6], R_t[7], R_t[8])
        u_a, v_a, w_a, p_a, q_a, r_a = air_relative(to_body, wind, u, v, w, p, q, r)
    height = hub_height(pv, ground, qpos, xmat)
    out = rotor_and_flybar(pv, u, v, w, p, q, r, u_a, v_a, w_a, p_a, q_a, r_a, act, pilot[0], pilot[1], pilot[2], pilot[3], height, rates)
    x, y, z = flip_yz(out[0], out[1], out[2])
    xfrc[0], xfrc[1], xfrc[2] = rotate(R, x, y, z)
    x, y, z = flip_yz(out[3], out[4], out[5])
    xfrc[3], xfrc[4], xfrc[5] = rotate(R, x, y, z)
    return out[6]
