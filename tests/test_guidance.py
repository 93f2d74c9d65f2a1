"""Smooth references (mjheli.control.guidance) and their feedforward (mjheli.control.design,
mjheli.control.controller): the planned motion keeps its limits, the feedforward is the linear
model's steady state, and the flights it gives: corners without overshoot, a half turn at the
bounded yaw rate, a steady acceleration flown at the tilt atan(a / g)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mjheli import cli
from mjheli.control.controller import HoverController
from mjheli.control.design import REFERENCE_NAMES, REFERENCE_STATES, make_design
from mjheli.control.guidance import Guidance, GuidanceLimits, Waypoints, path_error, rest_to_rest
from mjheli.control.trim import trim
from mjheli.errors import InputError
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.physics.params import R50, load_params
from mjheli.physics.state import EULER, POSITION, RATES, VELOCITY
from mjheli.plants.reference import ReferenceModel

FLIGHT_MODEL = load_params("models/r50-flight.toml")
STEP = 0.01  # s between the samples of a planned reference in the checks below
SAMPLES = 2000  # samples of a random plan, evenly over its time
# Float slack on a limit that the plan reaches exactly (the jerk-limited profile's segments end on it).
ROUND_OFF = 1e-9


# --- the planned reference ----------------------------------------------------------------------


def test_rest_to_rest_takes_the_closed_form_times():
    """A long leg cruises: L / v + v / a + a / j (each of the rise and fall takes v / a + a / j and
    covers half of v times that); a short one peaks below the speed with D(v) = L."""
    long_leg = rest_to_rest(40.0, 3.0, 2.0, 2.0)
    assert long_leg.duration == pytest.approx(40.0 / 3.0 + 3.0 / 2.0 + 2.0 / 2.0, rel=1e-12)
    short = rest_to_rest(2.0, 3.0, 2.0, 2.0)  # peaks below a^2 / j = 2 m/s, so never at the acceleration limit:
    v = (2.0 * math.sqrt(2.0) / 2.0) ** (2.0 / 3.0)  # D(v) = 2 v^1.5 / sqrt(j) = L, and the four ramps take sqrt(v / j) each
    assert short.duration == pytest.approx(4.0 * math.sqrt(v / 2.0), rel=1e-12)
    assert max(short.at(t)[1] for t in np.arange(0.0, short.duration, STEP)) == pytest.approx(v, rel=1e-3)
    trapezoid = rest_to_rest(math.pi, 0.5, 0.5)  # no jerk limit: a half turn at 0.5 rad/s, 0.5 rad/s^2
    assert trapezoid.duration == pytest.approx(math.pi / 0.5 + 0.5 / 0.5, rel=1e-12)
    assert trapezoid.at(trapezoid.duration + 1.0) == (math.pi, 0.0, 0.0, 0.0)


def _sampled(guidance: Guidance, times: np.ndarray) -> dict[str, np.ndarray]:
    references = [guidance.reference(t) for t in times]
    return {name: np.array([getattr(r, name) for r in references]) for name in references[0]._fields}


points = st.lists(st.tuples(*[st.floats(-20.0, 20.0)] * 3), min_size=1, max_size=5)


@given(points, st.floats(1.0, 6.0), st.floats(0.5, 4.0), st.floats(0.5, 8.0), st.floats(0.2, 1.0), st.floats(0.2, 2.0),
       st.floats(-2.0 * math.pi, 2.0 * math.pi), st.floats(-math.pi, math.pi))
def test_the_planned_reference_never_exceeds_its_limits(points, speed, acceleration, jerk, yaw_rate, yaw_acceleration,
                                                        heading, start_heading):
    """Over random waypoints and limits: speed, acceleration and jerk within the limits, on the
    path, continuous, at rest at the last point in the planned time; the heading turned the
    shorter way at the bounded rate and acceleration, then held."""
    limits = GuidanceLimits(acceleration, jerk, yaw_rate, yaw_acceleration)
    waypoints = Waypoints(np.array(points), speed=speed, heading=heading, turn_time=1.0, limits=limits)
    start = np.array([1.0, -2.0, 0.5])
    guidance = Guidance(waypoints, start, start_heading)
    turn = abs(math.remainder(heading - start_heading, 2.0 * math.pi))
    duration = max(guidance.path_duration, 1.0 + turn / yaw_rate + yaw_rate / yaw_acceleration) + 1.0
    times, step = np.linspace(0.0, duration, SAMPLES, retstep=True)
    plan = _sampled(guidance, times)
    assert np.linalg.norm(plan["velocity"], axis=1).max() <= speed * (1 + ROUND_OFF)
    assert np.linalg.norm(plan["acceleration"], axis=1).max() <= acceleration * (1 + ROUND_OFF)
    assert np.linalg.norm(plan["jerk"], axis=1).max() <= jerk * (1 + ROUND_OFF)
    assert path_error(plan["position"], np.vstack([start, waypoints.points])).max() < 1e-9
    assert np.linalg.norm(np.diff(plan["position"], axis=0), axis=1).max() <= speed * step * (1 + ROUND_OFF)  # continuous
    assert np.linalg.norm(np.diff(plan["velocity"], axis=0), axis=1).max() <= acceleration * step * (1 + ROUND_OFF)
    final = guidance.reference(guidance.path_duration)
    np.testing.assert_allclose(final.position, waypoints.points[-1], atol=1e-9)
    assert not final.velocity.any() and not final.acceleration.any()
    assert np.abs(plan["heading_rate"]).max() <= yaw_rate * (1 + ROUND_OFF)
    assert np.abs(plan["heading_acceleration"]).max() <= yaw_acceleration
    turned = np.unwrap(plan["heading"]) - plan["heading"][0]
    assert np.abs(turned).max() <= turn + 1e-9  # the shorter way, never beyond
    assert math.remainder(plan["heading"][-1] - heading, 2.0 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_collinear_legs_are_flown_without_a_stop_and_corners_with_one():
    straight = Guidance(Waypoints(np.array([[10.0, 0.0, 0.0], [20.0, 0.0, 0.0]]), speed=2.0), np.zeros(3), 0.0)
    assert straight.path_duration == pytest.approx(rest_to_rest(20.0, 2.0, 2.0, 2.0).duration, rel=1e-12)
    assert np.linalg.norm(straight.reference(5.0).velocity) == pytest.approx(2.0)  # cruising past 10 m
    corner = Guidance(Waypoints(np.array([[10.0, 0.0, 0.0], [10.0, 10.0, 0.0]]), speed=2.0), np.zeros(3), 0.0)
    stop = rest_to_rest(10.0, 2.0, 2.0, 2.0).duration
    assert corner.path_duration == pytest.approx(2.0 * stop, rel=1e-12)
    assert not corner.reference(stop).velocity.any()
    np.testing.assert_allclose(corner.reference(stop).position, [10.0, 0.0, 0.0])


def test_the_asked_velocity_is_the_reference_plus_the_position_error_within_the_speed():
    guidance = Guidance(Waypoints(np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0]]), speed=2.0, gain=0.4), np.zeros(3), 0.0)
    reference = guidance.reference(5.0)  # cruising north at 2 m/s
    np.testing.assert_allclose(guidance.velocity(reference, reference.position), [2.0, 0.0, 0.0])
    asked = guidance.velocity(reference, reference.position + np.array([0.0, 1.0, 0.0]))  # 1 m east of it: back west, within the speed
    assert asked[1] < 0.0 and np.linalg.norm(asked) == pytest.approx(2.0)
    held = guidance.reference(100.0)
    np.testing.assert_allclose(guidance.velocity(held, np.array([20.5, 0.0, 0.0])), [-0.2, 0.0, 0.0])


# --- the feedforward ----------------------------------------------------------------------------


@pytest.mark.parametrize("design, params", [("derived", R50), ("paper", R50), ("derived", FLIGHT_MODEL)])
def test_the_feedforward_is_the_linear_models_steady_state(design, params):
    """A x_ref + B u_ref gives the asked u', v', w', psi' and zero elsewhere (to 1e-9); x_ref
    leaves u, v, w, psi to the fed errors; the rates' block X' is the steady state's rate,
    A X' + B U' = X. A forward acceleration of 1 m/s^2 is a pitch of -1/g rad (the small-angle atan(a / g))."""
    spec = make_design(design, params)
    model, n = spec.model, len(spec.state_names)
    x_ref, u_ref = spec.feedforward[:n], spec.feedforward[n:]
    asked = [model.index(name) for name in REFERENCE_STATES]
    steady, rates = slice(0, 4), slice(4, 8)
    expected = np.zeros((n, 4))
    expected[asked, range(4)] = 1.0
    np.testing.assert_allclose(model.A @ x_ref[:, steady] + model.B @ u_ref[:, steady], expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(model.A @ x_ref[:, rates] + model.B @ u_ref[:, rates], x_ref[:, steady], rtol=0, atol=1e-9)
    assert not x_ref[asked].any()
    assert x_ref[model.index("theta"), REFERENCE_NAMES.index("a_x")] == pytest.approx(-1.0 / params.g, rel=1e-3)
    # laterally the trim's bank enters at first order: r50-flight.toml hangs rolled 4.3 deg for its tail
    # rotor's 32 N (7 % of the weight, docs/model.md 20), which the lateral balance shares with gravity
    bank = abs(math.sin(trim(params).state[EULER][0]))
    assert x_ref[model.index("phi"), REFERENCE_NAMES.index("a_y")] == pytest.approx(1.0 / params.g, rel=max(1e-3, bank))
    phi0, theta0 = trim(params).state[EULER][:2]  # a heading rate in a banked trim: r = cos(phi) cos(theta) psi' (4.26)
    assert x_ref[model.index("r"), REFERENCE_NAMES.index("psi_dot")] == pytest.approx(math.cos(phi0) * math.cos(theta0), rel=1e-3)


def test_a_zero_reference_leaves_every_float_as_without_it():
    ours, theirs = HoverController("derived", FLIGHT_MODEL), HoverController("derived", FLIGHT_MODEL)
    rng = np.random.default_rng(5)
    for _ in range(20):
        measurement = ours.spec.operating_outputs + rng.normal(0.0, 0.3, 7)
        np.testing.assert_array_equal(ours.command(measurement, np.zeros(len(REFERENCE_NAMES))), theirs.command(measurement))
    np.testing.assert_array_equal(ours.estimate, theirs.estimate)
    np.testing.assert_array_equal(ours.integrators, theirs.integrators)


def test_a_bad_reference_is_refused_in_one_line():
    controller = HoverController("derived")
    with pytest.raises(InputError, match=r"^reference must have 8 entries"):
        controller.command(controller.spec.operating_outputs, np.zeros(4))
    with pytest.raises(InputError, match=r"^reference out of range: a_x = 1e\+09"):
        controller.command(controller.spec.operating_outputs, [1e9, 0, 0, 0, 0, 0, 0, 0])


def test_a_steady_acceleration_is_flown_at_the_tilt_atan_a_over_g():
    """Asked 1.5 m/s^2 forward from hover (a straight leg at up to 6 m/s, still air, ideal
    sensors, r50-flight on the reference plant): over the steady part of the acceleration
    (t = 1.2-2.6 s, after the 0.75 s jerk ramp and the attitude's lag, at 1.2-3.3 m/s) the pitch
    is within 1 deg of -atan(1.5 / g) = -8.7 deg from trim (0.29-0.74 deg measured, growing with
    the speed: the fuselage drag, X_u = -0.05 1/s, asks up to 0.17 m/s^2 more at 3.3 m/s, 1.0 deg)
    and the flown acceleration within 0.1 m/s^2 of the asked (0.07 measured)."""
    hover = trim(FLIGHT_MODEL)
    limits = GuidanceLimits(acceleration=1.5, jerk=2.0)
    leg = Waypoints(np.array([[0.0, 0.0, 0.0], [200.0, 0.0, 0.0]]), speed=6.0, limits=limits)
    flight = fly_mission(ReferenceModel(FLIGHT_MODEL), controller_for("derived", FLIGHT_MODEL), hover.state, 3.0, waypoints=leg)
    steady = (flight.time >= 1.2) & (flight.time <= 2.6)
    pitch = flight.state[steady, EULER][:, 1] - hover.state[EULER][1]
    assert np.abs(np.degrees(pitch + math.atan(1.5 / FLIGHT_MODEL.g))).max() < 1.0
    acceleration = np.gradient(flight.state[:, VELOCITY][:, 0], flight.time)[steady]
    assert np.abs(acceleration - 1.5).max() < 0.1


# --- the flights --------------------------------------------------------------------------------


def test_a_square_is_flown_round_its_corners_without_overshoot():
    """40 m square at 3 m/s, still air, ideal sensors, r50-flight, reference plant: cross-track
    95th percentile 0.03 m and largest tilt 12.7 deg beyond the trim's measured (the step-velocity
    guidance flew 1.90 m and 29.7 deg); held within 0.1 m and 15 deg beyond the trim's tilt
    (atan(2 / g) = 11.5 deg asked at the acceleration limit; the trim hangs rolled 4.3 deg for the
    tail rotor's thrust, docs/model.md 20)."""
    square = Waypoints.square(40.0, (0.0, 0.0, 0.0), speed=3.0)
    hover = trim(FLIGHT_MODEL).state
    duration = math.ceil(Guidance(square, hover[POSITION], hover[EULER][2]).path_duration) + 2.0
    flight = fly_mission(ReferenceModel(FLIGHT_MODEL), controller_for("derived", FLIGHT_MODEL), hover, duration, waypoints=square)
    error = path_error(flight.state[:, POSITION], square.points)
    tilt = np.degrees(np.arccos(np.cos(flight.state[:, 6]) * np.cos(flight.state[:, 7])))
    assert np.percentile(error, 95) < 0.1, np.percentile(error, 95)
    trimmed = math.degrees(math.acos(math.cos(hover[6]) * math.cos(hover[7])))
    assert tilt.max() - trimmed < 15.0, (tilt.max(), trimmed)
    assert np.linalg.norm(flight.state[-1, :2]) < 0.1  # back at the start


@pytest.mark.parametrize("params", [R50, FLIGHT_MODEL], ids=["r50", "r50-flight"])
def test_a_half_turn_is_flown_at_the_bounded_yaw_rate(params):
    """A held heading pi from the start (asked as a step it crashed at 11.6 s, the yaw rate at
    7.8 rad/s): turned from t = 1 s at up to 0.5 rad/s, on the reference plant in still air, and
    held there; measured: a largest yaw rate of 0.5015 rad/s, the heading 1e-6 rad from the
    asked at the end, the hold within 8 mm."""
    hover = trim(params).state
    target = math.remainder(hover[EULER][2] + math.pi, 2.0 * math.pi)
    hold = Waypoints.hold(hover[POSITION], heading=target, turn_time=1.0)
    flight = fly_mission(ReferenceModel(params), controller_for("derived", params), hover, 12.0, waypoints=hold)
    assert np.abs(flight.state[:, RATES][:, 2]).max() < 0.5 * 1.01  # the limit, and the loop's overshoot on it
    assert abs(math.remainder(flight.state[-1, EULER][2] - target, 2.0 * math.pi)) < 1e-4
    assert path_error(flight.state[:, POSITION], hold.points).max() < 0.02


# --- mjheli fly --heading and --limit -----------------------------------------------------------


@pytest.mark.parametrize("arguments, message", [
    (["--hold", "--heading", "180"], r"argument --heading: heading must be in rad within \+-2 pi \(6.28319\), got 180"),
    (["--hold", "--heading", "one"], r"argument --heading: cannot read 'one' as a number"),
    (["--heading", "1"], r"argument --heading: the heading to hold needs --hold, --waypoints or --square"),
    (["--square", "20", "--limit", "jerk=-1"], r"argument --limit: guidance limit jerk must be positive, got -1.0 m/s\^3"),
    (["--square", "20", "--limit", "yaw=1"], r"argument --limit: expected NAME=VALUE with NAME one of acceleration, jerk"),
    (["--square", "20", "--limit", "jerk=1", "--limit", "jerk=2"], r"argument --limit: jerk is given more than once"),
    (["--limit", "jerk=1"], r"argument --limit: a limit of the path's reference needs --hold, --waypoints or --square"),
    (["--hold", "--turn-at", "10"], r"argument --turn-at: the time of the turn needs --heading, the heading to turn to"),
    (["--hold", "--heading", "pi", "--turn-at", "-1"], r"argument --turn-at: the turn's start time must not be negative, got -1 s"),
    (["--hold", "--heading", "pi", "--turn-at", "20"], r"argument --turn-at: the turn at t = 20 s begins after the flight's 20 s"),
    (["--turn-at", "1"], r"argument --turn-at: the time of the turn needs --hold, --waypoints or --square"),
])
def test_fly_refuses_a_bad_heading_or_limit_in_one_line(arguments, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["fly", "--headless", *arguments])
    assert exit_info.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error.startswith("mjheli fly: error: ") and "Traceback" not in error
    assert re.search(message, error), error


def test_the_python_api_refuses_bad_headings_and_limits():
    with pytest.raises(InputError, match=r"heading must be in rad within \+-2 pi"):
        Waypoints.hold((0.0, 0.0, 0.0), heading=90.0)
    with pytest.raises(InputError, match="guidance limit yaw_rate must be positive"):
        GuidanceLimits(yaw_rate=0.0)
    with pytest.raises(InputError, match=r"guidance limit acceleration .* must be a finite number"):
        GuidanceLimits(acceleration=math.inf)
    with pytest.raises(InputError, match="the turn's start time must not be negative"):
        Waypoints.hold((0.0, 0.0, 0.0), turn_time=-1.0)


def test_fly_turns_at_the_time_asked(capsys, monkeypatch):
    """--turn-at sets the time the turn to --heading begins: the flight it flies is the Waypoints with that
    turn_time (the README's half turn at t = 10 s, flown from the command line)."""
    flown = []
    real_fly_mission = cli.fly_mission
    monkeypatch.setattr(cli, "fly_mission", lambda *a, **k: flown.append(k["waypoints"]) or real_fly_mission(*a, **k))
    assert cli.main(["fly", "--headless", "--hold", "--heading", "pi", "--turn-at", "1.5", "--duration", "2"]) == 0
    assert flown[0].heading == math.pi and flown[0].turn_time == 1.5
    assert "hold error: 95th percentile" in capsys.readouterr().out
