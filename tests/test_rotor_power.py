"""The main rotor's torque from its power (`[options] rotor_torque = "power"`, docs/model.md section 20)
against momentum theory: hover, forward speed's profile power, climb, the ground's saving; the
option and its field refused where inconsistent."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.optimize import brentq

from mjheli.control.trim import sweep_speeds, trim, trim_sweep
from mjheli.errors import InputError, ParameterError
from mjheli.physics import rotor
from mjheli.physics.params import MODEL_DIR, R50, load_params
from mjheli.physics.state import STATE_NAMES

FLIGHT = load_params(MODEL_DIR / "r50-flight.toml")
WEIGHT = FLIGHT.m * FLIGHT.g


def profile_power(params) -> float:
    """(sigma C_d0 / 8) rho A (Omega R)^3, by hand from the file's fields."""
    solidity = params.B * params.c / (math.pi * params.R)
    return solidity * params.C_d0 / 8.0 * params.rho * math.pi * params.R**2 * (params.Omega * params.R) ** 3


def hover_velocity(params, thrust: float) -> float:
    """Momentum theory's induced velocity in hover, v_h = sqrt(T / (2 rho A))."""
    return math.sqrt(thrust / (2.0 * params.rho * math.pi * params.R**2))


def shaft_power(params, thrust: float, v_i: float, **motion: float) -> float:
    """The power the shaft gives the main rotor, -Q Omega, from the kernel."""
    return -rotor.main_rotor_drag(params, thrust, v_i=v_i, **motion) * params.Omega


def thrust_at(params, w: float, thrust: float) -> tuple[float, float]:
    """(T, v_i) of the level rotor moving at w [m/s] (FRD: negative climbs) at the collective
    that makes its thrust `thrust`, solved to the last bits of theta_0."""
    def excess(theta_0: float) -> float:
        return rotor.thrust_inflow(params, u=0.0, v=0.0, w=w, beta_1s=0.0, beta_1c=0.0, theta_0=theta_0)[0] - thrust

    theta_0 = brentq(excess, 0.0, 0.5, xtol=1e-15, rtol=1e-15)
    return rotor.thrust_inflow(params, u=0.0, v=0.0, w=w, beta_1s=0.0, beta_1c=0.0, theta_0=theta_0)


def test_hover_power_is_induced_plus_profile_power():
    """Q Omega = -(T v_h + P_0) in hover, with the kernel's v_i the momentum-theory v_h; the figure
    of merit T v_h / P is 0.583 on r50-flight.toml, and the report's torque is 14 % of the induced
    power alone (docs/model.md 20)."""
    thrust, v_i = rotor.thrust_inflow(FLIGHT, u=0.0, v=0.0, w=0.0, beta_1s=0.0, beta_1c=0.0, theta_0=0.1026)
    assert v_i == pytest.approx(hover_velocity(FLIGHT, thrust), rel=1e-11)
    expected = thrust * v_i + profile_power(FLIGHT)
    assert rotor.main_rotor_drag(FLIGHT, thrust, v_i=v_i) * FLIGHT.Omega == pytest.approx(-expected, rel=1e-12)
    assert FLIGHT.profile_power == pytest.approx(profile_power(FLIGHT), rel=1e-15)
    induced = WEIGHT * hover_velocity(FLIGHT, WEIGHT)
    figure_of_merit = induced / (induced + profile_power(FLIGHT))
    assert figure_of_merit == pytest.approx(0.5840, abs=5e-5)
    report_power = -rotor.main_rotor_drag(R50, WEIGHT) * R50.Omega
    assert report_power / induced == pytest.approx(0.1442, abs=5e-5)


def test_the_trim_flies_the_power_and_the_tail_rotor_carries_it():
    """At the flight file's hover trim the rotor kernel's torque is the closed form of the state it
    solved (no speed, so w_r = 0), and the blade-element tail rotor cancels it: N = -l_t T_TR +
    Q cos beta_1s cos beta_1c = 0, T_TR = -32.4 N against the report torque's -2.7 N."""
    hover = trim(FLIGHT)
    names = dict(zip(STATE_NAMES, hover.state))
    out = rotor.evaluate_rotor(
        FLIGHT, **{n: names[n] for n in ("u", "v", "w", "p", "q", "r", "beta_CR1s", "beta_CR1c", "beta_1s", "beta_1c", "r_fb")},
        **dict(zip(("u_lat", "u_long", "u_col", "u_ped"), hover.inputs)),
    )
    assert max(abs(names[n]) for n in ("u", "v", "w")) < 1e-12
    thrust, v_i = out.main_rotor.T, out.main_rotor.v_i
    assert out.Q * FLIGHT.Omega == pytest.approx(-(thrust * v_i + profile_power(FLIGHT)), rel=1e-12)
    tilt = math.cos(out.main_rotor.beta_1s) * math.cos(out.main_rotor.beta_1c)
    tail_thrust = out.T_TR
    assert tail_thrust == pytest.approx(out.Q * tilt / FLIGHT.l_t, rel=1e-9)
    assert tail_thrust == pytest.approx(-32.396, abs=5e-4)


@pytest.mark.parametrize("axis", ["u", "v"])
def test_profile_power_grows_with_the_advance_ratio_squared(axis):
    """At fixed T and v_i, and a level disc moving in its plane (w_r = 0), -Q Omega - T v_i =
    P_0 (1 + 4.6 mu^2), mu = speed / (Omega R), forwards and sideways alike."""
    thrust, v_i = WEIGHT, 4.0
    for speed in (0.0, 5.0, 10.0, 20.0):
        mu = speed / (FLIGHT.Omega * FLIGHT.R)
        profile = shaft_power(FLIGHT, thrust, v_i, **{axis: speed}) - thrust * v_i
        assert profile == pytest.approx(profile_power(FLIGHT) * (1.0 + 4.6 * mu * mu), rel=1e-12)


@pytest.mark.parametrize("climb", [0.1, 0.5, 2.0, 5.0, 20.0])
def test_climb_power_is_momentum_theory(climb):
    """At a climb rate W (w = -W) and the thrust T = m g, the rotor's power grows by momentum theory's

        dP = T (W/2 + sqrt((W/2)^2 + v_h^2)) - T v_h,

    its induced velocity v_i = -W/2 + sqrt((W/2)^2 + v_h^2) solving (6.2) exactly, and its profile
    power the hover one (mu = 0). The climb's potential-energy rate T W is not all of it: for W << v_h
    the faster flow through the disc lowers the induced power, and dP = T W (1/2 + W / (8 v_h) - ...)
    is half of T W; for W >> v_h the induced velocity vanishes and dP = T (W - v_h + v_h^2/W - ...)
    tends to T W. So dP/(T W) rises from 1/2 to 1 and "m g W / figure of merit" (1.71 m g W with
    the file's 0.584) overstates the climb power at every rate.

    Tolerance: the inflow solve stops within 1e-12 (1 + v_i) m/s, 6e-12 m/s here, which is T times
    that, 3e-9 W, per power; the thrust is matched to 1e-10 N (2e-9 W at v_i + W <= 21 m/s); the
    powers' rounding is 1e-16 of 4 kW. 1e-7 W bounds the sum over both powers with a margin of 10."""
    hover_thrust, hover_v_i = thrust_at(FLIGHT, 0.0, WEIGHT)
    thrust, v_i = thrust_at(FLIGHT, -climb, WEIGHT)
    v_h = hover_velocity(FLIGHT, WEIGHT)
    assert thrust == pytest.approx(WEIGHT, abs=1e-10) and hover_thrust == pytest.approx(WEIGHT, abs=1e-10)
    assert v_i == pytest.approx(-climb / 2.0 + math.sqrt((climb / 2.0) ** 2 + v_h**2), abs=1e-11)
    increase = shaft_power(FLIGHT, thrust, v_i, w=-climb) - shaft_power(FLIGHT, hover_thrust, hover_v_i)
    expected = WEIGHT * (climb / 2.0 + math.sqrt((climb / 2.0) ** 2 + v_h**2) - v_h)
    assert increase == pytest.approx(expected, abs=1e-7)
    share = increase / (WEIGHT * climb)
    assert 0.5 < share < 1.0
    if climb < v_h:
        assert share == pytest.approx(0.5 + climb / (8.0 * v_h), abs=(climb / v_h) ** 3 / 64.0)
    else:
        assert 1.0 - v_h / climb < share < 1.0 - v_h / climb + (v_h / climb) ** 2


def test_the_ground_effect_saves_power_through_the_reduced_inflow():
    """Near the ground the kernel's v_i at a thrust is k^(3/2) of the one in free air (docs/model.md
    18.4), and the torque takes that v_i: at the hub height R (k = 15/16) the induced power at the
    same thrust is 9.2 % lower."""
    height = FLIGHT.R
    k = 1.0 - (1.0 / 4.0) ** 2
    thrust, v_i = rotor.thrust_inflow(FLIGHT, u=0.0, v=0.0, w=0.0, beta_1s=0.0, beta_1c=0.0, theta_0=0.1, height=height)
    assert v_i == pytest.approx(k**1.5 * hover_velocity(FLIGHT, thrust), rel=1e-11)
    zero = dict.fromkeys(("u", "v", "w", "p", "q", "r", "beta_CR1s", "beta_CR1c", "beta_1s", "beta_1c", "r_fb", "u_lat", "u_long"), 0.0)
    out = rotor.evaluate_rotor(FLIGHT, **zero, u_col=0.1, u_ped=0.1, height=height)
    assert (out.main_rotor.T, out.main_rotor.v_i) == pytest.approx((thrust, v_i), rel=1e-12)
    assert -out.Q * FLIGHT.Omega == pytest.approx(thrust * v_i + profile_power(FLIGHT), rel=1e-12)
    assert 1.0 - k**1.5 == pytest.approx(0.0923, abs=5e-5)


def test_a_windmilling_rotor_freewheels():
    """Where the air drives the rotor (w_r > v_i + P_0 / T) the freewheel leaves the fuselage no torque,
    Q = 0 exactly; just short of it the shaft still gives the small positive power of the formula."""
    thrust, v_i = 5773.0, 5.5  # Table 11.5's case 3, a 60 m/s descent (docs/model.md 20)
    assert rotor.main_rotor_drag(FLIGHT, thrust, v_i=v_i, w=60.0) == 0.0
    balance = v_i + profile_power(FLIGHT) / thrust  # w_r at which the shaft's power is zero
    assert shaft_power(FLIGHT, thrust, v_i, w=balance + 1e-6) == 0.0
    assert shaft_power(FLIGHT, thrust, v_i, w=balance - 0.01) == pytest.approx(thrust * 0.01, rel=1e-6)


def test_the_report_torque_reads_no_inflow_and_the_power_needs_it():
    assert R50.rotor_torque == "report" and R50.power_torque_code == 0.0 and FLIGHT.power_torque_code == 1.0
    assert rotor.main_rotor_drag(R50, WEIGHT, v_i=3.0, u=5.0, w=-1.0) == rotor.main_rotor_drag(R50, WEIGHT)
    with pytest.raises(InputError, match="give the induced velocity v_i"):
        rotor.main_rotor_drag(FLIGHT, WEIGHT)


@pytest.mark.parametrize("changes, message", [
    (dict(rotor_torque="momentum"), "option 'rotor_torque' must be one of 'report', 'power', got 'momentum'"),
    (dict(rotor_torque="power", A_Q=None, B_Q=None), "rotor_torque = 'power' takes its torque from field\\(s\\) C_d0 .*: give C_d0$"),
    (dict(rotor_torque="power", C_d0=0.01), "rotor_torque = 'power' .*: remove A_Q, B_Q$"),
    (dict(C_d0=0.01), "rotor_torque = 'report' takes its torque from field\\(s\\) A_Q, B_Q .*: remove C_d0$"),
    (dict(B_Q=None), "rotor_torque = 'report' .*: give B_Q$"),
    (dict(rotor_torque="power", A_Q=None, B_Q=None, C_d0=-0.01), "field 'C_d0' must not be negative"),
])
def test_an_inconsistent_rotor_torque_is_refused_in_one_line(changes, message):
    with pytest.raises(ParameterError, match=message) as error:
        R50.replace(**changes)
    assert "\n" not in str(error.value)


def test_a_flight_file_without_its_profile_drag_is_refused_by_name(tmp_path):
    path = tmp_path / "no-profile-drag.toml"
    path.write_text("\n".join(line for line in (MODEL_DIR / "r50-flight.toml").read_text().splitlines() if not line.startswith("C_d0")))
    with pytest.raises(ParameterError, match=f"^{re.escape(str(path))}: rotor_torque = 'power' .*: give C_d0$"):
        load_params(path)


def _momentum_power(params, speed: float) -> float:
    """Level flight by momentum theory with Glauert's inflow for this rotor: the thrust balances the weight
    and the fuselage's drag D = rho/2 S_fx V^2 (section 15.5) with the disc tilted by atan(D / m g), v_i
    from v_i = v_h^2 / sqrt((V cos a)^2 + (V sin a + v_i)^2), and P = T v_i + P_0 (1 + 4.6 mu^2) + D V."""
    weight, drag = params.m * params.g, 0.5 * params.rho * params.S_fx * speed**2
    thrust, tilt = math.hypot(weight, drag), math.atan2(drag, weight)
    hover = thrust / (2.0 * params.rho * math.pi * params.R**2)
    v_i = brentq(lambda v: v - hover / math.hypot(speed * math.cos(tilt), speed * math.sin(tilt) + v), 1e-6, 50.0)
    mu = speed * math.cos(tilt) / (params.Omega * params.R)
    return thrust * v_i + profile_power(params) * (1.0 + 4.6 * mu**2) + drag * speed


def test_the_power_curve_has_the_bucket_momentum_theory_gives():
    """Level trims over 0-20 m/s on r50-flight.toml: the least power lies between 5 and 15 m/s, at the
    speed momentum theory with Glauert's inflow gives (9 m/s, within the sweep's 1 m/s step), and lies
    below the hover power by what it gives within 3 %. The trims' power and the closed form agree to
    0.5 % at hover and at the bucket: the closed form leaves out the tail rotor's share of the lift
    (0.3 % of T), the flapping's tilt of the thrust and the fuselage's drag in the downwash, which the
    trims fly (measured: -0.24 % at hover, -0.04 % at 9 m/s; the drop 742 W against 750 W)."""
    speeds = sweep_speeds(0.0, 20.0, 1.0)
    sweep = trim_sweep(FLIGHT, speeds)
    assert sweep.failure is None
    power = np.array([point.power for point in sweep.trims])
    closed = np.array([_momentum_power(FLIGHT, speed) for speed in speeds])
    bucket, expected = int(power.argmin()), int(closed.argmin())
    assert 5.0 <= speeds[bucket] <= 15.0 and abs(speeds[bucket] - speeds[expected]) <= 1.0
    for i in (0, bucket):
        assert power[i] == pytest.approx(closed[i], rel=5e-3), (speeds[i], power[i], closed[i])
    assert power[0] - power[bucket] == pytest.approx(closed[0] - closed[expected], rel=0.03)


@pytest.mark.parametrize("climb", [1.0, 3.0])
def test_a_climbing_trim_takes_momentum_theorys_climb_power(climb):
    """Vertical climb at W on r50-flight.toml: the trim's power grows over the hover's as momentum theory
    gives, T_c (W/2 + sqrt((W/2)^2 + v_c^2)) - T_h v_h with v^2 = T / (2 rho A) at each trim's thrust
    (docs/model.md 20; not m g W / FM, which overstates it; the climb's larger torque asks more of the
    tail rotor, whose share of the lift changes T a little), within 1 % of the increase."""
    hover, climbing = trim(FLIGHT), trim(FLIGHT, climb=climb)
    v_h, v_c = (math.sqrt(point.thrust / (2.0 * FLIGHT.rho * math.pi * FLIGHT.R**2)) for point in (hover, climbing))
    expected = climbing.thrust * (climb / 2.0 + math.sqrt((climb / 2.0) ** 2 + v_c**2)) - hover.thrust * v_h
    assert climbing.power - hover.power == pytest.approx(expected, rel=0.01)
