"""The ground under the plants (docs/model.md section 18): where the skids are, how they meet it.

The ground is a flat plane at a NED height z [m] (positive down: 10.0 is 10 m below the start), or
none (None, the default: free air, the plants as they always flew). `set_ground(z)` of either plant
takes it. On the MuJoCo plant the skid and fuselage collision geoms of models/r50.xml then collide
with the scene's floor, a spring-damper of the constants below; the reference model stays an
airborne model and stops with `GroundError` when a skid reaches the ground. Both feel the ground
through the rotor's ground effect where the parameter file turns it on.

The skids' geometry is read from models/r50.xml, so that both plants meet the ground at the same
points: `SKID_ENDS` are the centres of the end spheres of the two skid capsules (FRD, from the
COG) and `SKID_RADIUS` their radius.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from mjheli.physics.params import MODEL_DIR
from mjheli.physics.state import checked_number

AIRFRAME_MJCF = MODEL_DIR / "r50.xml"
FLOOR = "floor"  # the plane of models/scene.xml
SKIDS = ("skid_left_collision", "skid_right_collision")
FUSELAGE = "fuselage_collision"  # so that a tip-over is a contact, not a pass-through
COLLISION_GEOMS = (*SKIDS, FUSELAGE)
# MuJoCo meets a capsule and a plane at up to two points, its end spheres (engine_collision_primitive.c,
# mjc_PlaneCapsule): the most contacts the skids can have at once.
SKID_CONTACTS = 2 * len(SKIDS)

# --- the skids' contact (docs/model.md 18.2) -----------------------------------------------------
# Not published for the R-50 (neither the report nor the identified model gives the landing gear);
# a model helicopter's bent aluminium skids typically give 1-2 cm under the aircraft's weight.
SKID_DEFLECTION = 0.015  # m, static deflection under the full weight on level ground
SKID_DAMPING_RATIO = 1.0  # of the heave mode on the skids: critically damped, no bounce
GROUND_FRICTION = 0.8  # sliding: aluminium tubes on dry asphalt or short grass, 0.6-1
# MuJoCo's impedance d, constant (solimp dmin = dmax, so the spring is linear in the penetration):
# each contact then acts as the spring-damper below plus an added mass N d / (1 - d) = 0.4 % of the
# body's (N = 4 contacts), where d near 1 would make the contact a near-hard constraint whose
# deflection no longer follows from a stiffness (docs/model.md 18.2).
CONTACT_IMPEDANCE = 0.001
LOADED_CONTACTS = 4  # the skids' end spheres carry the weight on level ground: 4 contacts
# MuJoCo's friction rows have no position term: a side force F makes the resting helicopter creep at
# F / (4 c r), r the ratio of the friction rows' impedance to the normal's (elliptic cones, MuJoCo's
# impratio), which multiplies their damping. The largest stable r: the fastest friction mode, the
# roll over the contact points a depth h below the COG, damps at 4 r c h^2 / I_xx, and RK4 holds
# up to 2.8 of it per step; this keeps it at 2.2 (docs/model.md 18.2).
FRICTION_STEP_RATE = 2.2


def _skid_geometry() -> tuple[np.ndarray, float]:
    """The skid capsules' end centres (FRD, (4, 3)) and radius, from models/r50.xml's collision geoms."""
    spec = mujoco.MjSpec.from_file(str(AIRFRAME_MJCF))
    ends, radii = [], set()
    for name in SKIDS:
        geom = spec.geom(name)
        ends += [geom.fromto[:3], geom.fromto[3:]]
        radii.add(float(geom.size[0]))
    assert len(radii) == 1, f"the skids of {AIRFRAME_MJCF} have different radii {radii}"
    frd = np.array(ends) * (1.0, -1.0, -1.0)  # FLU -> FRD
    frd.flags.writeable = False
    return frd, radii.pop()


SKID_ENDS, SKID_RADIUS = _skid_geometry()


def checked_ground(z) -> float | None:
    """A ground's NED height [m]: a finite number, or None for no ground."""
    return None if z is None else checked_number(z, "the ground's NED height z [m, positive down] (or None: no ground)")


def skid_spring(mass: float, g: float) -> tuple[float, float]:
    """(k [N/m], c [N s/m]) of each of the `LOADED_CONTACTS` skid contacts of a helicopter of `mass`
    [kg] under gravity `g`: N springs k take the weight m g at the deflection delta, k = m g / (N delta),
    and the heave mode on them (stiffness N k) has the damping ratio zeta, c = 2 zeta sqrt(N k m) / N."""
    stiffness = mass * g / (LOADED_CONTACTS * SKID_DEFLECTION)
    return stiffness, 2.0 * SKID_DAMPING_RATIO * math.sqrt(LOADED_CONTACTS * stiffness * mass) / LOADED_CONTACTS


def friction_impedance_ratio(mass: float, g: float, I_xx: float, timestep: float) -> float:
    """MuJoCo's impratio for the skids: the friction rows' damping r times the normal's, with the roll
    over the contact points (`SKID_ENDS` and `SKID_RADIUS` below the COG) damped at FRICTION_STEP_RATE
    per `timestep`: r = rate I_xx / (4 c h^2 dt), c of `skid_spring`."""
    depth = float(SKID_ENDS[:, 2].max()) + SKID_RADIUS
    return FRICTION_STEP_RATE * I_xx / (LOADED_CONTACTS * skid_spring(mass, g)[1] * depth**2 * timestep)


def contact_parameters(mass: float, g: float, inverse_weight: float) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's (solref, solimp) that make each skid contact the spring-damper of `skid_spring`,
    on a body whose contact rows MuJoCo weighs with `inverse_weight` (its body_invweight0: 1/m for
    the R-50's free body).

    With constant impedance d a contact row's force is D (K d (-r) - B r') - D a_r, with
    D = d / ((1 - d) inverse_weight), and K = -solref[0] / d^2, B = -solref[1] / d in MuJoCo's
    direct form (r the distance, negative inside, a_r its acceleration): so solref =
    -(1 - d) inverse_weight (k, c), and the last term is the added mass D (docs/model.md 18.2).
    """
    d = CONTACT_IMPEDANCE
    solref = -(1.0 - d) * inverse_weight * np.array(skid_spring(mass, g))
    solimp = np.array([d, d, 0.001, 0.5, 2.0])  # dmin = dmax: width, midpoint and power do not enter
    return solref, solimp


@dataclasses.dataclass(frozen=True)
class GroundContact:
    """One contact of the helicopter with the ground (`MujocoPlant.contacts`), in the NED earth frame.

    MuJoCo meets a skid capsule at up to two points (its end spheres), the fuselage at one.
    """

    part: str  # "skid_left", "skid_right" or "fuselage"
    point: np.ndarray  # (3,) NED [m], the contact point (midway between the surfaces)
    normal_force: float  # N, the ground's push along its normal (up), >= 0
    force: np.ndarray  # (3,) NED [N], the whole force of the ground on the helicopter: normal and friction
    depth: float  # m, how far the part is pressed into the ground (the skid's deflection there)
