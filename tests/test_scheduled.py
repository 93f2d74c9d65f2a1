"""The scheduled design (mjheli.control.design.ScheduledDesign): LQ designs over a grid of trims,
interpolated on the asked flight, bumpless, flown by the mission loop about the asked speed."""

from __future__ import annotations

import copy
import dataclasses
import importlib.util
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from mjheli.control.controller import HoverController
from mjheli.control.design import (
    SCHEDULE_CLIMBS,
    SCHEDULE_SPEEDS,
    DesignArrays,
    derived_design,
    make_design,
    scheduled_design,
    with_noise,
)
from mjheli.control.guidance import Guidance, Waypoints
from mjheli.errors import ConditionsWarning, InputError
from mjheli.flights.flight import initial_state
from mjheli.flights.mission import controller_for, fly_mission, operating_flight
from mjheli.physics.frames import body_to_earth, rotate
from mjheli.physics.params import MODEL_DIR, R50, load_params
from mjheli.physics.state import EULER, MEASUREMENT_NAMES, VELOCITY
from mjheli.plants.registry import make_plant

FLIGHT = load_params(MODEL_DIR / "r50-flight.toml")


def _script():
    path = Path(__file__).resolve().parents[1] / "scripts" / "envelope_flights.py"
    loader = importlib.util.spec_from_file_location("envelope_flights", path)
    module = importlib.util.module_from_spec(loader)
    loader.loader.exec_module(module)
    return module


def _equal(a: DesignArrays, b: DesignArrays) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b))


@pytest.fixture(scope="module")
def schedule():
    return scheduled_design(FLIGHT)


def test_hover_point_is_the_derived_design_bit_for_bit(schedule):
    """Same operating point, same arrays: the grid's design at 0 m/s level and the scheduled design
    itself (what flies without a path) are `derived`, float for float, on both files."""
    for params, design in ((FLIGHT, schedule), (R50, scheduled_design(R50))):
        derived = derived_design(params).arrays
        hover = design.grid[SCHEDULE_CLIMBS.index(0.0)][SCHEDULE_SPEEDS.index(0.0)]
        assert _equal(hover.arrays, derived) and _equal(design.arrays, derived) and _equal(design.arrays_at(0.0, 0.0), derived)
        assert np.array_equal(hover.L, derived_design(params).L)
        weights = zip(dataclasses.astuple(hover.weights), dataclasses.astuple(derived_design(params).weights))
        assert all(np.array_equal(x, y) for x, y in weights)


def test_grid_designs_are_made_at_their_trims(schedule):
    """Each grid design's operating point is the trim of its speed and climb: its body velocity
    turned into NED has that horizontal speed and that climb."""
    for j, climb in enumerate(SCHEDULE_CLIMBS):
        for i, speed in enumerate(SCHEDULE_SPEEDS):
            state = schedule.grid[j][i].model.operating_state
            north, east, down = rotate(body_to_earth(*map(float, state[EULER])), *map(float, state[VELOCITY]))
            assert (math.hypot(north, east), -down) == pytest.approx((speed, climb), abs=1e-9)  # the track: the sideslip's


def test_interpolation_is_exact_at_grid_points_and_linear_between(schedule):
    for j, climb in enumerate(SCHEDULE_CLIMBS):
        for i, speed in enumerate(SCHEDULE_SPEEDS):
            assert schedule.arrays_at(speed, climb) is schedule.grid[j][i].arrays
    a, b = schedule.grid[1][2].arrays, schedule.grid[1][3].arrays  # 5 and 7.5 m/s, level
    for weight in (0.25, 0.5, 0.9):
        between = schedule.arrays_at(5.0 + 2.5 * weight, 0.0)
        for name, x, y, z in zip(DesignArrays._fields, a, b, between):
            if np.array_equal(x, y):
                assert np.array_equal(z, x), name
            else:
                np.testing.assert_allclose(z, (1 - weight) * np.asarray(x) + weight * np.asarray(y), rtol=1e-12, atol=1e-15,
                                           err_msg=name)
    corners = [schedule.grid[k][m].arrays for k in (1, 2) for m in (4, 5)]  # 10, 12.5 m/s at 0, 2 m/s climb
    middle = schedule.arrays_at(11.25, 1.0)
    for field in ("L_x", "K", "Phi", "operating_inputs", "estimate_offset"):
        expected = sum(np.asarray(getattr(c, field)) for c in corners) / 4.0
        np.testing.assert_allclose(getattr(middle, field), expected, rtol=1e-12, atol=1e-15)


DEVIATION = np.array([0.3, -0.2, 0.1, 0.02, -0.01, 0.01, 0.05])  # from the operating point: u, v, w, p, q, r, psi


def _measured(schedule, speed: float) -> np.ndarray:
    """A measurement DEVIATION off the trim at `speed`, as the mission feeds it (the velocity error on top of the
    operating velocity)."""
    return schedule.arrays_at(speed, 0.0).operating_outputs + DEVIATION


def _flown(schedule, speed: float, steps: int = 50) -> HoverController:
    """A controller about `speed` after `steps` samples of `_measured`."""
    controller = HoverController(schedule)
    controller.operate_at(speed, 0.0)
    for _ in range(steps):
        controller.command(_measured(schedule, speed))
    return controller


def _command_after_move(controller: HoverController, speed: float) -> np.ndarray:
    """The next command of a copy of `controller` moved to `speed`."""
    moved = copy.copy(controller)
    moved._x_hat, moved._x_i = controller._x_hat.copy(), controller._x_i.copy()
    moved.operate_at(speed, 0.0)
    return moved.command(_measured(controller.spec, speed))


def test_bumpless_the_command_moves_by_order_step(schedule):
    """Moving the operating point by h moves the command by c h (its slope, the same at h and h / 10
    to 1 %), and across a grid point (7.5 m/s) its value from either side is the same to O(h)."""
    controller = _flown(schedule, 6.0)
    base = _command_after_move(controller, 6.0)
    jumps = [np.abs(_command_after_move(controller, 6.0 + h) - base) for h in (1e-3, 1e-4)]
    np.testing.assert_allclose(jumps[1] * 10.0, jumps[0], rtol=0.01, atol=1e-12)
    assert np.max(jumps[0]) < 1e-3 * 0.1  # a slope below 0.1 rad (or N / 100) per m/s
    at_grid = _flown(schedule, 7.5)
    commands = [_command_after_move(at_grid, 7.5 + h) for h in (-1e-9, 0.0, 1e-9)]
    assert np.max(np.abs(commands[0] - commands[1])) < 1e-9 and np.max(np.abs(commands[2] - commands[1])) < 1e-9


def test_the_estimate_is_carried_absolute_but_the_velocity_deviation_as_it_is(schedule):
    controller = _flown(schedule, 6.0)
    before_absolute, before_deviation = controller.estimate.copy(), controller.estimate - controller.operating_point
    controller.operate_at(9.0, 0.0)
    names = controller.estimate_names
    velocity = [names.index(name) for name in ("u", "v", "w")]
    others = [i for i in range(len(names)) if i not in velocity]
    np.testing.assert_allclose(controller.estimate[others], before_absolute[others], rtol=0, atol=1e-15)
    np.testing.assert_allclose((controller.estimate - controller.operating_point)[velocity], before_deviation[velocity],
                               rtol=0, atol=1e-14)
    controller.reset()
    assert controller.operating_point is schedule.arrays.estimate_offset  # a new flight starts about hover


def test_real_sensors_redesign_every_grid_predictor(schedule):
    R_ex, R_ey = np.full(len(schedule.state_names), 1e-3), np.full(len(MEASUREMENT_NAMES), 1e-2)
    noisy = with_noise(schedule, R_ex, R_ey)
    assert not np.array_equal(noisy.grid[1][6].K, schedule.grid[1][6].K)
    assert np.array_equal(noisy.grid[1][6].L, schedule.grid[1][6].L)
    assert np.array_equal(noisy.arrays_at(15.0, 0.0).K, with_noise(schedule.grid[1][6], R_ex, R_ey).K)


def test_operating_flight_is_the_asked_velocity_along_the_heading():
    assert operating_flight(np.array([3.0, 4.0, -1.0]), math.atan2(4.0, 3.0)) == pytest.approx((5.0, 1.0))
    assert operating_flight(np.array([0.0, 4.0, 0.0]), 0.0) == pytest.approx((0.0, 0.0))  # sideways: hover's
    assert operating_flight(np.array([-2.0, 0.0, 0.0]), 0.0)[0] == 0.0  # backwards: hover's


def test_guidance_facing_the_course_turns_at_rest_before_each_leg():
    square = Waypoints.square(20.0, (0.0, 0.0, 0.0), speed=2.0, face_course=True)
    guidance = Guidance(square, np.zeros(3), 0.0)
    held = Guidance(dataclasses.replace(square, face_course=False), np.zeros(3), 0.0)
    turn = math.pi + 1.0  # s: a quarter turn at 0.5 rad/s, 0.5 rad/s^2: ramps of 1 s (0.25 rad each), (pi/2 - 0.5) / 0.5 between
    assert guidance.path_duration == pytest.approx(held.path_duration + 3 * turn, rel=1e-12)
    headings, speeds = [], []
    for t in np.arange(0.0, guidance.path_duration, 0.05):
        reference = guidance.reference(t)
        headings.append(reference.heading)
        speeds.append(np.linalg.norm(reference.velocity))
        if np.linalg.norm(reference.velocity) > 1e-9:  # moving: along the leg it faces
            direction = reference.velocity / np.linalg.norm(reference.velocity)
            assert math.atan2(direction[1], direction[0]) == pytest.approx(reference.heading, abs=1e-9)
        elif abs(reference.heading_rate) > 0.0:
            assert np.linalg.norm(reference.velocity) == 0.0
    assert max(np.abs(np.diff(np.unwrap(headings)))) <= 0.5 * 0.05 + 1e-12  # within the yaw-rate limit
    with pytest.raises(InputError, match="face their course"):
        Waypoints.square(20.0, (0.0, 0.0, 0.0), heading=1.0, face_course=True)


def test_bad_grids_and_speeds_beyond_the_grid_are_refused(schedule):
    for speeds, match in (((0.0, 5.0, 5.0), "strictly increasing"), ((2.5, 5.0), "include 0"), ((-5.0, 0.0, 5.0), "at least 0"),
                          ((0.0, math.nan), "finite")):
        with pytest.raises(InputError, match=match):
            scheduled_design(FLIGHT, speeds=speeds)
    with pytest.raises(InputError, match="no trim at speed 25 m/s: its grid spans 0 to 20 m/s"):
        schedule.arrays_at(25.0, 0.0)
    with pytest.raises(InputError, match="one operating point"):
        HoverController("derived").operate_at(5.0, 0.0)
    with pytest.raises(InputError, match="trims end at 20 m/s, and the path asks up to 25 m/s"):
        fly_mission(make_plant("reference", FLIGHT), controller_for("scheduled", FLIGHT), initial_state({}, FLIGHT), 1.0,
                    waypoints=Waypoints([[100.0, 0.0, 0.0]], speed=25.0, face_course=True))


def test_a_climb_beyond_the_grid_flies_its_end_with_one_warning():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fly_mission(make_plant("reference", FLIGHT), controller_for("scheduled", FLIGHT), initial_state({}, FLIGHT), 2.0,
                    waypoints=Waypoints([[0.0, 0.0, -50.0]], speed=3.0))
    held = [w for w in caught if issubclass(w.category, ConditionsWarning)]
    assert len(held) == 1 and "beyond the scheduled design's trims (-2 to 2 m/s)" in str(held[0].message)


def test_scheduled_is_a_registered_design():
    assert make_design("scheduled", FLIGHT).name == "scheduled"


def test_acceleration_to_5_m_s_along_a_line():
    """From hover to 5 m/s along a line north on the MuJoCo plant (6 s: the speed-up takes 3.5 s).
    Measured: cross-track at most 11.0 mm, speed error at most 0.028 m/s (the derived design: 15.0 mm,
    0.028 m/s); the bounds are twice those. (With the report's constant torque it was 1.0 mm: the
    power's torque, docs/model.md 20, falls as the speed grows, and the tail rotor's side force with it.)"""
    waypoints = Waypoints([[60.0, 0.0, 0.0]], speed=5.0, face_course=True)
    trajectory = fly_mission(make_plant("mujoco", FLIGHT), controller_for("scheduled", FLIGHT), initial_state({}, FLIGHT), 6.0,
                             waypoints=waypoints)
    cross, speed = _script().errors(trajectory, waypoints)
    assert np.max(cross) < 0.022 and np.max(np.abs(speed)) < 0.056
    assert trajectory.state[-1, 3] == pytest.approx(5.0, abs=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("direction", [0.0, 2.0])
@pytest.mark.parametrize("sensors", ["ideal", "rtk"])
@pytest.mark.parametrize("flight", ["sweep", "square"])
def test_judged_flights_hold_the_issues_limits(flight, sensors, direction):
    """The issue's limits for the scheduled design on its judged flights: seeds 1-3 in a 5 m/s wind
    with turbulence towards 0 rad and 2 rad from north, and calm air."""
    script = _script()
    cross_limit, speed_limit = script.LIMITS[flight]
    airs = [(script.WIND, seed) for seed in (1, 2, 3)] + ([(0.0, 1)] if direction == 0.0 else [])
    for wind, seed in airs:
        result = script.judged("scheduled", flight, sensors, wind, seed, direction)
        assert result.crashed is None
        assert result.cross_track <= cross_limit and result.speed_error <= speed_limit, (wind, seed, result)


def test_fly_cli_flies_the_scheduled_design_facing_the_course(capsys):
    from mjheli.cli import main
    assert main(["fly", "--params", str(MODEL_DIR / "r50-flight.toml"), "--design", "scheduled", "--square", "20",
                 "--speed", "3", "--face-course", "--headless", "--duration", "5"]) == 0
    assert "scheduled design" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["fly", "--square", "20", "--face-course", "--heading", "1", "--headless"])
    assert "--face-course: the heading follows the course" in capsys.readouterr().err


def test_fly_cli_refuses_a_path_beyond_the_schedule_in_one_line_exit_2(capsys):
    from mjheli.cli import main
    with pytest.raises(SystemExit) as exit_:
        main(["fly", "--params", str(MODEL_DIR / "r50-flight.toml"), "--design", "scheduled", "--square", "200", "--speed", "30",
              "--face-course", "--headless"])
    assert exit_.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "the scheduled design's trims end at 20 m/s, and the path asks up to 30 m/s" in error[0]
