"""Take-off and landing (issue 24): the phases of mjheli.control.phases flown by the mission loop on
the MuJoCo plant over the ground, mission files, and the CLI's --takeoff, --land and --mission.

The judged flights: models/r50-flight.toml and models/r50.toml, RTK sensors and servos, take off,
climb to 5 m, a 20 m square at 2 m/s, land on the start point, in calm air and in a 5 m/s wind
with turbulence from the wind, seeds 1-5: touchdown at most 0.5 m/s down and 0.3 m/s across,
within 0.5 m of the start, a bounce under 2 cm, no tip-over."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from mjheli import cli
from mjheli.control.design import SAMPLE_TIME
from mjheli.control.guidance import Waypoints
from mjheli.control.mission_file import load_mission
from mjheli.control.phases import (
    DOWN_TIME,
    SKID_DEPTH,
    FlightPlan,
    Landing,
    TakeOff,
    planned_duration,
    resting_state,
    skid_height,
)
from mjheli.errors import InputError
from mjheli.flights.mission import controller_for, fly_mission, yaw_balanced_pedal
from mjheli.flights.touchdown import exceeded, touchdown
from mjheli.physics.params import MODEL_DIR, load_params
from mjheli.physics.rotor import hub_height
from mjheli.physics.state import EULER, POSITION, PSI, U_COL, U_PED
from mjheli.plants.ground import SKID_DEFLECTION
from mjheli.plants.registry import make_plant


def _landing_script():
    spec = importlib.util.spec_from_file_location("scripts_landing", Path(__file__).resolve().parents[1] / "scripts" / "landing.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


LANDING = _landing_script()
MODELS, SQUARE, GROUND = LANDING.MODELS, LANDING.SQUARE, LANDING.GROUND


def _fly(model: str, wind: float, seed: int, plan: FlightPlan, wind_direction: float = 0.0):
    """`plan` as scripts/landing.py flies its judged flights."""
    return LANDING.judged_flight(model, wind, seed, plan, wind_direction)


def _judge(flight, model: str) -> None:
    figures = touchdown(flight)
    assert exceeded(figures) == [], figures  # the limits (mjheli.flights.touchdown.LIMITS)
    # it stays down: at flat pitch over the last 2 s, the skids carrying the weight (within 5 %: the
    # rotor's thrust at flat pitch in the wind and its gusts) with the signed inflow of r50-flight.toml;
    # with the report's (6.2) of r50.toml the reversed-thrust root at flat pitch (docs/model.md 18.5)
    # presses it down harder (measured up to 648 N on the skids, seed 5 in calm air), never less
    params = load_params(MODEL_DIR / f"{model}.toml")
    last = slice(-round(2.0 / SAMPLE_TIME), None)
    assert set(flight.mission.phase[last]) == {"down"} and (flight.applied[last, U_COL] == 0.0).all()
    weight, carried = params.m * params.g, flight.mission.skid_force[last].mean()
    assert carried == pytest.approx(weight, rel=0.05) if params.inflow == "signed" else carried > 0.95 * weight
    assert flight.mission.height_over_ground[last].max() < 0.0


def test_resting_state_rests_on_the_skids():
    """The resting start presses the skids in by their static deflection and stays there on MuJoCo at flat
    pitch: the skids carry the weight m g, the COG moves less than 0.1 mm in 0.5 s."""
    params = load_params(MODEL_DIR / "r50-flight.toml")
    start = resting_state(GROUND)
    assert skid_height(GROUND, start[POSITION], *start[EULER][:2]) == pytest.approx(-SKID_DEFLECTION, abs=1e-12)
    plant = make_plant("mujoco", params)
    plant.set_ground(GROUND)
    plant.reset(start)
    plant.step(np.array([0.0, 0.0, 0.0, 0.0]), n=500)
    assert abs(plant.state[2] - start[2]) < 1e-4
    assert sum(c.normal_force for c in plant.contacts()) == pytest.approx(params.m * params.g, rel=0.01)


def test_at_flat_pitch_on_the_skids_it_is_still():
    """The issue's stillness: at rest on the skids, the rotor at flat pitch and the pedal balancing its
    profile torque (the tail rotor pushes 13 N sideways on r50-flight.toml), the COG drifts less than
    1 mm/s and the heading turns less than 0.01 deg/s (docs/model.md 18.2: measured 0.75 mm/s)."""
    params = load_params(MODEL_DIR / "r50-flight.toml")
    start = resting_state(GROUND)
    inputs = np.zeros(4)
    inputs[U_PED] = yaw_balanced_pedal(params, inputs, start, hub_height(params.vector, GROUND, start[2], 0.0, 0.0),
                                       params.input_limits)
    plant = make_plant("mujoco", params)
    plant.set_ground(GROUND)
    plant.reset(start)
    plant.step(inputs, n=1000)  # the contact settles in the first second
    settled = plant.state
    plant.step(inputs, n=2000)
    drift = np.hypot(*(plant.state[:2] - settled[:2])) / 2.0
    assert drift < 1e-3, drift
    assert abs(math.degrees(plant.state[PSI] - settled[PSI])) / 2.0 < 0.01


def test_a_hop_takes_off_and_lands_within_the_thresholds():
    """The default run's representative: calm air, seed 1, r50-flight.toml: take off to 3 m and land at the start."""
    flight = _fly("r50-flight", 0.0, 1, FlightPlan(TakeOff(3.0), None, 0.0, Landing()))
    _judge(flight, "r50-flight")
    phases = flight.mission.phase
    assert phases[0] == "ground" and "climb" in phases and "descend" in phases
    figures = touchdown(flight)
    assert 0.5 < figures.liftoff_time < 3.5  # the collective reaches the hover's (in ground effect) at 0.05 rad/s
    # the climb's top: 3 m within the position loop's error
    assert GROUND - SKID_DEPTH - flight.state[:, 2].min() == pytest.approx(3.0, abs=0.1)
    # down, it stays still: the pedal balances the rotor's torque at flat pitch (holding the touchdown
    # pedal it turned 0.4 deg in 2 s, MuJoCo's friction being soft), and it creeps under 1 mm/s
    last = slice(-round(2.0 / SAMPLE_TIME), None)
    assert abs(np.degrees(np.ptp(np.unwrap(flight.state[last, PSI])))) < 0.02
    assert np.ptp(flight.state[last, :2], axis=0).max() < 2e-3


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(1, 6))
@pytest.mark.parametrize("wind", [0.0, 5.0])
@pytest.mark.parametrize("model", MODELS)
def test_the_judged_square_lands_within_the_thresholds(model, wind, seed):
    """The issue's judged flight: models/missions/square.toml on each model, calm and 5 m/s with turbulence, seeds 1-5."""
    _judge(_fly(model, wind, seed, None), model)


def test_the_square_mission_file_reads_as_its_plan():
    plan = load_mission(SQUARE, GROUND)
    top = (0.0, 0.0, GROUND - 5.0 - SKID_DEPTH)
    assert (plan.takeoff, plan.hold, plan.landing) == (TakeOff(5.0), 2.0, Landing(point=(0.0, 0.0)))
    square = Waypoints.square(20.0, top, speed=2.0)
    np.testing.assert_array_equal(plan.waypoints.points, square.points)
    others = [field.name for field in dataclasses.fields(Waypoints) if field.name != "points"]
    assert [getattr(plan.waypoints, name) for name in others] == [getattr(square, name) for name in others]


def test_a_mission_file_with_waypoints_reads_their_heights_over_the_ground(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('[[phase]]\nkind = "waypoints"\npoints = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]\nspeed = 1.5\n'
                    '[[phase]]\nkind = "land"\npoint = [4.0, 5.0]\ntouchdown_speed = 0.2\n')
    plan = load_mission(path, 12.0)
    np.testing.assert_allclose(plan.waypoints.points, [[1, 2, 12 - 3 - SKID_DEPTH], [4, 5, 12 - 6 - SKID_DEPTH]], rtol=0, atol=1e-15)
    assert plan.waypoints.speed == 1.5 and plan.takeoff is None
    assert plan.landing == Landing(point=(4.0, 5.0), touchdown_speed=0.2)


BAD_MISSIONS = [
    ('[[phase]]\nkind = "loop"\n', "phase 1: unknown phase kind 'loop'; the kinds are takeoff, square, waypoints, hold, land"),
    ('[[phase]]\nkind = "takeoff"\n', "phase 1 (takeoff) misses height"),
    ('[[phase]]\nkind = "hold"\nduration = 1.0\nspeed = 2.0\n', "phase 1 (hold) has no field 'speed'"),
    ('[[phase]]\nkind = "land"\n[[phase]]\nkind = "takeoff"\nheight = 5.0\n', "the phases come in the order takeoff, path, hold, land"),
    ('[[phase]]\nkind = "land"\npoint = [20000.0, 0.0]\n', "beyond the 10000 m of the map"),
    ('[[phase]]\nkind = "takeoff"\nheight = -1.0\n', "the take-off height must be positive"),
    ('title = "x"\n', "has 'title' besides [[phase]] tables"),
    ("[[phase]\n", "is not valid TOML"),
]


@pytest.mark.parametrize("text, message", BAD_MISSIONS)
def test_a_bad_mission_file_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=r"bad\.toml"):
        load_mission(path, GROUND)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["fly", "--headless", "--mission", str(path)])
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert len(captured.err.splitlines()) == 1 and message in captured.err and "argument --mission" in captured.err, captured.err
    assert captured.out == ""


@pytest.mark.parametrize("arguments, message", [
    (["--offset", "z=9.9", "--hold"], "argument --height or --offset: the flight starts with its skids 0.467 m below the ground"),
    (["--takeoff", "5", "--case", "3"], "argument --case: a take-off starts resting on the ground"),
    (["--mission", str(SQUARE), "--square", "10"], "argument --mission: the file holds the whole flight; leave out --square"),
    (["--takeoff", "0"], "argument --takeoff"),
    (["--mission="], "argument --mission: the path is empty"),
])
def test_bad_take_off_and_landing_arguments_are_one_line_and_exit_2(capsys, arguments, message):
    """A ground above the start, and options that contradict a take-off, before anything flies."""
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["fly", "--headless", *arguments])
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert len(captured.err.splitlines()) == 1 and message in captured.err, captured.err


def test_take_off_and_landing_need_the_mujoco_plant():
    params = load_params(MODEL_DIR / "r50.toml")
    with pytest.raises(InputError, match="the reference plant models no ground contact"):
        fly_mission(make_plant("reference", params), controller_for("derived", params), resting_state(GROUND), 1.0,
                    plan=FlightPlan(TakeOff(2.0)))


def test_the_planned_duration_adds_up_the_phases():
    """A take-off to 5 m: the collective's whole range at 0.05 rad/s (3.5 s), then the climb of
    5.015 m (from the skids 1.5 cm in to 5 m over the ground) at 0.5 m/s after 1 s of 0.5 m/s^2 at
    each end; a landing from hover at z = 0: settle 4 s, sink the 9.435 m to the flare's 1.5 m at
    0.7 m/s, through the flare (1 m / 0.6 m/s) ln 7, the last 0.5 m at 0.1 m/s, the 20 s of patience,
    the collective's ramp down at 0.2 rad/s (0.875 s) and DOWN_TIME."""
    limits = (0.0, 0.175)
    climb = 2.0 + (5.015 - 0.5) / 0.5
    assert planned_duration(FlightPlan(TakeOff(5.0)), resting_state(GROUND)[POSITION], 0.0, GROUND, limits) == pytest.approx(
        3.5 + climb, rel=1e-12)
    landing = 4.0 + (9.435 - 1.5) / 0.7 + math.log(7.0) / 0.6 + 5.0 + 20.0 + 0.875 + DOWN_TIME
    assert planned_duration(FlightPlan(landing=Landing()), np.zeros(3), 0.0, GROUND, limits) == pytest.approx(landing, rel=1e-12)


def test_fly_takeoff_prints_the_lift_off(capsys):
    """`mjheli fly --takeoff 1 --land` for 4 s: it lifts off (the summary says when) and is still in the air at the end.
    It is not replayed on the reference model (which cannot rest on the ground), and has no time to hover."""
    assert cli.main(["fly", "--headless", "--takeoff", "1", "--land", "--sensors", "rtk", "--servos", "--duration", "4"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("mjheli fly: resting on the ground 10 m below z = 0, derived design, 4 s on the MuJoCo plant")
    lift = float(out.split("lift-off: at t = ")[1].split(" s")[0])
    assert 0.5 < lift < 3.5
    assert "  touchdown: none within the flight (fly longer: --duration)" in out
    assert "  on the ground: largest roll" in out
    assert "  reference model: not replayed, the flight was on the ground and it models no ground contact\n" in out
    assert "time to hover" not in out and "mujoco/reference difference" not in out
