"""The ground under the plants (docs/model.md section 18): the skids' contact on the MuJoCo plant,
the reference model's GroundError, the rotor's ground effect, and that flights far from the
ground (or with none) are unchanged to the bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjheli import MujocoPlant, ReferenceModel
from mjheli.control.controller import HoverController
from mjheli.errors import GroundError, InputError
from mjheli.flights.flight import SCENARIOS, fly, initial_state
from mjheli.physics.params import MODEL_DIR, R50, load_params
from mjheli.physics.rotor import CLOSED_FORM_TOP, GROUND_EFFECT_TOP, ground_effect_factor, thrust_inflow
from mjheli.physics.state import EULER, N_STATES, RATES, VELOCITY, W, Z
from mjheli.plants.ground import SKID_DEFLECTION, SKID_ENDS, SKID_RADIUS
from mjheli.plants.reference import lowest_skid_point

FLIGHT = load_params(MODEL_DIR / "r50-flight.toml")
GROUND = 10.0  # m, NED: the default Conditions.height below the start
SKID_DEPTH = float(SKID_ENDS[:, 2].max()) + SKID_RADIUS  # m below the COG: the skids' lowest point, level
ZERO = (0.0, 0.0, 0.0, 0.0)  # flat pitch, no cyclic, no pedal (the report's ideal tail rotor: no yaw torque)


def resting(ground: float = GROUND) -> np.ndarray:
    """Level, at rest, the skids just touching the ground."""
    state = np.zeros(N_STATES)
    state[Z] = ground - SKID_DEPTH
    return state


def test_the_skids_are_read_from_the_mjcf():
    assert SKID_ENDS.tolist() == [[0.5, -0.35, 0.55], [-0.5, -0.35, 0.55], [0.5, 0.35, 0.55], [-0.5, 0.35, 0.55]]
    assert SKID_RADIUS == 0.015


@pytest.mark.parametrize("plant", [MujocoPlant, ReferenceModel])
@pytest.mark.parametrize("bad", ["10", math.nan, math.inf, True, [10.0]])
def test_a_ground_is_a_finite_number_or_none(plant, bad):
    p = plant()
    with pytest.raises(InputError, match="ground's NED height z") as error:
        p.set_ground(bad)
    assert "\n" not in str(error.value)
    p.set_ground(np.float64(3.0))
    assert p.ground == 3.0
    p.set_ground(None)
    assert p.ground is None


def test_without_ground_or_far_above_it_the_mujoco_flight_is_unchanged_to_the_bit():
    """Table 11.5 case 10 for 10 s: no ground, and a ground 100 m below (contacts on, nothing to
    touch, the ground effect 1.0 beyond 5 R), fly the identical floats; so does the flight-validated
    model, whose ground effect is on, open loop over 2 s."""
    start, controller = initial_state(SCENARIOS[10].offsets), HoverController("derived")
    flights = []
    for ground in (None, 100.0):
        plant = MujocoPlant()
        plant.set_ground(ground)
        flights.append(fly(plant, controller, start, 10.0, scenario=10).state)
    assert np.array_equal(flights[0], flights[1])
    for kind in (MujocoPlant, ReferenceModel):
        runs = []
        for ground in (None, 100.0):
            plant = kind(FLIGHT)
            plant.set_ground(ground)
            plant.reset(np.zeros(N_STATES))
            runs.append([plant.step((0.01, -0.01, 0.09, 0.05), 10) for _ in range(200)])
        assert np.array_equal(runs[0], runs[1]), kind.name


SIGNED = R50.replace(inflow="signed")  # the report's aircraft with the induced velocity along the thrust (section 18.5)


@pytest.mark.parametrize("params, largest_speed, largest_rate", [(SIGNED, 1e-3, 1e-6), (R50, 5e-3, 1e-4)],
                         ids=["signed-inflow", "report-inflow"])
def test_the_helicopter_rests_on_its_skids_at_their_deflection(params, largest_speed, largest_rate):
    """Flat pitch (u_col = 0, its lower limit), rotor running: the thrust at rest is 0 (the report's
    blades have no twist), so the skids carry the whole weight m g. With the signed inflow it is
    still after 2 s: every speed below 1 mm/s (the only force besides the weight, the tail rotor's
    8 mN, creeps it sideways at F / (4 c) = 3.7 um/s), rates below 1e-6 rad/s. The report's (6.2)
    keeps v_i >= 0 when the skids' micro-motion makes w_b just negative, and its reversed-thrust
    root (docs/model.md 18.5) jostles the resting aircraft: it is not still, measured 3.0 mm/s up and
    down, a few mm, and 5.5e-5 rad/s; bounded here. Each of the four contacts is pressed in by SKID_DEFLECTION: the impedance is constant
    (solimp dmin = dmax), so the spring is linear and the deflection is m g / (4 k) exactly, up to the
    side force's roll moment (0.5 um)."""
    plant = MujocoPlant(params)
    plant.set_ground(GROUND)
    plant.reset(resting())
    settled = plant.step(ZERO, 2000)
    assert plant.on_ground
    for _ in range(30):
        state = plant.step(ZERO, 100)
        assert np.all(np.abs(state[VELOCITY]) < largest_speed) and np.all(np.abs(state[RATES]) < largest_rate)
    assert abs(state[Z] - settled[Z]) < 5.0 * largest_speed  # within 5 mm on the report's inflow
    if params is R50:
        return  # jostled: its contacts' depths and forces vary from step to step
    contacts = plant.contacts()
    assert sorted(c.part for c in contacts) == ["skid_left", "skid_left", "skid_right", "skid_right"]
    np.testing.assert_allclose([c.depth for c in contacts], SKID_DEFLECTION, rtol=0, atol=1e-6)
    weight = R50.m * R50.g
    np.testing.assert_allclose(sum(c.normal_force for c in contacts), weight, rtol=1e-9)
    np.testing.assert_allclose(sum(c.force for c in contacts), [0.0, 0.0, -weight], rtol=0, atol=0.01)
    for c in contacts:  # the point lies midway between skid surface and ground
        assert c.point[2] == pytest.approx(GROUND + c.depth / 2, abs=1e-9)
    np.testing.assert_allclose(state[Z], GROUND - SKID_DEPTH + SKID_DEFLECTION, rtol=0, atol=1e-6)


def test_reading_the_contacts_does_not_change_the_flight():
    runs = []
    for read in (False, True):
        plant = MujocoPlant()
        plant.set_ground(GROUND)
        start = resting()
        start[W] = 0.5  # coming down at 0.5 m/s
        plant.reset(start)
        states = []
        for _ in range(100):
            states.append(plant.step(ZERO, 10))
            if read:
                plant.contacts()
        runs.append(states)
    assert np.array_equal(runs[0], runs[1])


def test_a_touchdown_does_not_bounce():
    """Critically damped skids: from 1 m/s down, the helicopter stays on the ground after touching it."""
    plant = MujocoPlant()
    plant.set_ground(GROUND)
    start = resting()
    start[Z] -= 0.01
    start[W] = 1.0
    plant.reset(start)
    touched = []
    for _ in range(100):
        plant.step(ZERO, 5)
        touched.append(plant.on_ground)
    first = touched.index(True)
    assert all(touched[first:])


def test_a_tip_over_is_a_contact_of_the_fuselage():
    plant = MujocoPlant(rotor=False)
    plant.set_ground(GROUND)
    start = np.zeros(N_STATES)
    start[EULER] = (math.pi, 0.0, 0.0)  # upside down: the fuselage's top, 0.2 m over the COG, is lowest
    start[Z] = GROUND - 0.2 + 0.005
    plant.reset(start)
    assert [c.part for c in plant.contacts()] == ["fuselage"]


def test_the_reference_model_stops_where_a_skid_reaches_the_ground():
    """Without the rotor a free fall from rest, z(t) = z0 + g t^2 / 2: GroundError at the end of the
    first step in which the skids' lowest point reaches the ground, with that time and speed g t."""
    plant = ReferenceModel(rotor=False)
    plant.set_ground(GROUND)
    start = resting()
    start[Z] -= 1.0
    plant.reset(start)
    h = plant.timestep
    expected = math.ceil(math.sqrt(2.0 * 1.0 / R50.g) / h) * h
    with pytest.raises(GroundError, match="skids reached the ground") as error:
        plant.step(ZERO, 1000)
    assert error.value.time == pytest.approx(expected, abs=1e-12)
    assert error.value.speed == pytest.approx(R50.g * expected, rel=1e-9)
    assert plant.time == error.value.time and plant.state[W] == error.value.speed
    assert GROUND <= lowest_skid_point(plant.state, SKID_ENDS, SKID_RADIUS) < GROUND + error.value.speed * h
    tilted = resting()
    tilted[EULER] = (0.3, 0.0, 0.0)  # rolled: the lower skid (the right one) is 0.35 sin(0.3) m lower
    assert lowest_skid_point(tilted, SKID_ENDS, SKID_RADIUS) == pytest.approx(
        GROUND - SKID_DEPTH + 0.35 * math.sin(0.3) + 0.55 * math.cos(0.3) + SKID_RADIUS, abs=1e-12)


# --- ground effect -----------------------------------------------------------------------------


def test_ground_effect_is_exactly_none_far_away_without_ground_or_option():
    R = FLIGHT.R
    for height in (GROUND_EFFECT_TOP * R, 10.0 * R, math.inf, math.nan):
        assert ground_effect_factor(FLIGHT, height) == 1.0
    for height in (0.0, 0.5 * R, R, 3.0 * R):
        assert ground_effect_factor(R50, height) == 1.0  # the report's model: option off
    assert ground_effect_factor(FLIGHT, 4.999 * R) < 1.0


def test_ground_effect_is_the_closed_form_and_fades_out_smoothly():
    R = FLIGHT.R
    for x in (0.5, 0.8, 1.0, 2.0, 3.0, CLOSED_FORM_TOP):
        assert ground_effect_factor(FLIGHT, x * R) == pytest.approx(1.0 - (1.0 / (4.0 * x)) ** 2, rel=1e-15)
    assert ground_effect_factor(FLIGHT, 0.3 * R) == ground_effect_factor(FLIGHT, 0.5 * R) == 0.75
    step = 1e-6 * R
    for top, slope in ((CLOSED_FORM_TOP * R, 2.0 * R**2 / (16.0 * (CLOSED_FORM_TOP * R) ** 3)), (GROUND_EFFECT_TOP * R, 0.0)):
        below = (ground_effect_factor(FLIGHT, top) - ground_effect_factor(FLIGHT, top - step)) / step
        above = (ground_effect_factor(FLIGHT, top + step) - ground_effect_factor(FLIGHT, top)) / step
        assert below == pytest.approx(slope, abs=1e-6) and above == pytest.approx(slope, abs=1e-6)  # C1
    heights = np.linspace(0.5 * R, 5.0 * R, 400)
    assert np.all(np.diff([ground_effect_factor(FLIGHT, z) for z in heights]) > 0.0)


@pytest.mark.parametrize("height_in_radii", [1.0, 2.0, "touchdown"])
def test_thrust_at_constant_induced_power_grows_as_cheeseman_and_bennett(height_in_radii):
    """Hovering at hub height z, the solved (T, v_i) spend the induced power P = T v_i; out of ground
    effect the same power gives T_oge = (2 rho A P^2)^(1/3) (momentum theory, (6.2) in hover), and
    T / T_oge = 1 / (1 - (R / 4z)^2). At touchdown the hub is 0.765 m = 0.497 R over the ground, held
    at R / 2: T / T_oge = 4 / 3."""
    R = FLIGHT.R
    height = SKID_DEPTH + FLIGHT.h_m if height_in_radii == "touchdown" else height_in_radii * R
    thrust, v_i = thrust_inflow(FLIGHT, u=0.0, v=0.0, w=0.0, beta_1s=0.0, beta_1c=0.0, theta_0=0.1, height=height)
    free_thrust = (2.0 * FLIGHT.rho * FLIGHT.A * (thrust * v_i) ** 2) ** (1.0 / 3.0)
    x = max(height / R, 0.5)
    assert thrust / free_thrust == pytest.approx(1.0 / (1.0 - (1.0 / (4.0 * x)) ** 2), rel=1e-10)
    if height_in_radii == "touchdown":
        assert height / R == pytest.approx(0.497, abs=1e-3) and thrust / free_thrust == pytest.approx(4.0 / 3.0, rel=1e-10)
    assert thrust > thrust_inflow(FLIGHT, u=0.0, v=0.0, w=0.0, beta_1s=0.0, beta_1c=0.0, theta_0=0.1)[0]  # same pitch: more thrust


def test_both_plants_feel_the_ground_effect_at_the_same_hub_height():
    """A tilted, moving helicopter 2 m over the ground: the reference model's rotor-state
    derivatives (first-order flapping follows v_i) equal the MuJoCo plant's, which finds the hub's
    height through its own frames; and the ground changed them."""
    state = np.zeros(N_STATES)
    state[Z], state[EULER], state[VELOCITY], state[RATES] = GROUND - 2.0, (0.2, -0.15, 0.7), (1.0, -0.5, 0.3), (0.1, 0.05, -0.2)
    inputs = (0.01, -0.02, 0.09, 0.05)
    reference, free = ReferenceModel(FLIGHT), ReferenceModel(FLIGHT)
    reference.set_ground(GROUND)
    near, far = reference.derivatives(state, inputs), free.derivatives(state, inputs)
    forces = []
    for ground in (GROUND, None):
        plant = MujocoPlant(FLIGHT)
        plant.set_ground(ground)
        plant.reset(state)
        plant.forward(inputs)
        forces.append(plant.data.xfrc_applied[plant.model.body("r50").id, :3].copy())
        np.testing.assert_allclose(plant.data.act_dot, (near if ground else far)[12:], rtol=0, atol=1e-10)
    assert np.max(np.abs(near[12:] - far[12:])) > 1e-4 and near[W] < far[W] - 0.01  # more thrust near the ground
    # the rotor's extra force: the same on both plants (m times the change of the body acceleration)
    assert np.linalg.norm(forces[0] - forces[1]) == pytest.approx(FLIGHT.m * np.linalg.norm(near[VELOCITY] - far[VELOCITY]), rel=1e-9)
