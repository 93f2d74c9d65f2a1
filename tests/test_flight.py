"""Closed-loop flights of Table 11.5 and the hover metric."""

import dataclasses
import math

import numpy as np
import pytest

from mjheli.control.controller import HoverController
from mjheli.errors import ReplayDivergedError
from mjheli.flights.flight import SCENARIOS, fly, initial_state, make_plant, replay, time_to_hover
from mjheli.flights.scenario_table import ScenarioResult, format_table, run_scenarios
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.state import N_STATES, PSI, STATE_NAMES, U
from mjheli.plants.registry import PLANTS, Plant


@pytest.fixture(scope="module")
def derived():
    return HoverController("derived")


def test_scenarios_are_table_11_5():
    assert [SCENARIOS[c].report_time_s for c in range(1, 11)] == [16, 9, 2, 14, 18, 10, 10, 14, 16, 10]
    assert SCENARIOS[1].description == "u = 14 m/s"
    assert SCENARIOS[9].description == "u = v = w = 3 m/s, phi = theta = psi = pi/4"
    assert SCENARIOS[10].description == "u = v = w = 0.2 m/s, phi = theta = psi = 0.2 rad"
    start = initial_state(SCENARIOS[5].offsets)
    assert start[STATE_NAMES.index("theta")] == pytest.approx(math.pi / 2)


def test_make_plant_rejects_unknown_names():
    with pytest.raises(ValueError, match="'mujoco', 'reference'"):
        make_plant("simulink")


def test_every_registered_plant_satisfies_the_protocol_and_labels_its_flights(derived):
    assert sorted(PLANTS) == ["mujoco", "reference"]
    for name in PLANTS:
        plant = make_plant(name)
        assert isinstance(plant, Plant) and plant.name == name
        assert fly(plant, derived, initial_state({}), duration=0.04).plant == name


def _synthetic(states):
    n = len(states)
    return Trajectory(
        time=np.arange(n) * 0.02, state=np.array(states), commanded=np.zeros((n, 4)), applied=np.zeros((n, 4)),
        estimate=np.zeros((n, 13)), estimate_names=STATE_NAMES[3:], measurement=np.zeros((n, 7)),
        plant="reference", design="derived",
    )


def test_time_to_hover_is_the_last_entry_into_the_hover_box():
    hover, fast, turned = np.zeros(N_STATES), np.zeros(N_STATES), np.zeros(N_STATES)
    fast[U] = 0.6
    turned[PSI] = 0.15  # yaw counts: "every |Euler angle|"
    assert time_to_hover(_synthetic([fast, hover, turned, hover, hover])) == pytest.approx(0.06)
    assert time_to_hover(_synthetic([hover, hover])) == 0.0
    assert time_to_hover(_synthetic([hover, fast])) is None
    wrapped = np.zeros(N_STATES)
    wrapped[PSI] = 2 * math.pi - 0.05  # the same heading as -0.05 rad
    assert time_to_hover(_synthetic([wrapped])) == 0.0


def test_reference_model_reports_the_euler_singularity(derived):
    records = run_scenarios(cases=[5], plants=("reference",), duration=0.1)
    assert isinstance(records[0], ScenarioResult)
    assert records[0].time_to_hover_s is None
    assert "Euler singularity" in records[0].error
    assert "case 5" in format_table(records)


@pytest.fixture(scope="module")
def case_10_flights():
    return run_scenarios(cases=[10], plants=("mujoco", "reference"), designs=("derived",), duration=10.0)


@pytest.mark.slow
def test_case_10_hovers_and_the_plants_agree(case_10_flights):
    for record in case_10_flights:
        assert record.error is None
        assert record.time_to_hover_s is not None and record.time_to_hover_s < SCENARIOS[10].report_time_s
        assert record.max_velocity_difference_m_s < 1e-3


def test_replay_follows_a_flight_and_raises_when_it_diverges(derived):
    reference = make_plant("reference")
    flight = fly(reference, derived, initial_state(SCENARIOS[10].offsets), duration=2.0)
    replayed = replay(make_plant("reference"), flight)
    assert np.abs(replayed - flight.state).max() < 1e-9  # same model, same inputs: same flight
    with pytest.raises(ReplayDivergedError, match="diverged at t ="):
        nudged = dataclasses.replace(flight, applied=flight.applied + np.array([0.01, 0.0, 0.0, 0.0]))
        replay(make_plant("reference"), nudged, max_deviation=1e-3)
    mujoco_replay = replay(make_plant("mujoco"), flight)
    assert mujoco_replay.shape == flight.state.shape


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(SCENARIOS))
def test_every_case_hovers_on_mujoco_faster_than_the_report(derived, case):
    """Issue 4's judgement: each case of Table 11.5 reaches hover on the MuJoCo plant with the
    derived design within the 30 s flight, and sooner than the report's time."""
    trajectory = fly(make_plant("mujoco"), derived, initial_state(SCENARIOS[case].offsets), duration=30.0)
    hover_time = time_to_hover(trajectory)
    assert hover_time is not None, f"case {case} never settles in the hover box"
    assert hover_time < SCENARIOS[case].report_time_s
