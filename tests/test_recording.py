"""The rerun recording: a saved .rrd holds the entities, the sim_time timeline and the trajectory's values."""

from __future__ import annotations

import numpy as np
import pytest
from rerun.chunk import RrdReader

from mjheli import R50, ReferenceModel, trim
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.frames import euler_to_quaternion, flip_yz, quaternion_ned_to_mujoco
from mjheli.physics.state import EULER, INPUT_NAMES, MEASUREMENT_NAMES, PHI, POSITION, STATE_NAMES, U_LAT, VELOCITY
from mjheli.recording.flight_recording import blueprint, log_flight, new_stream, save_recording

from rrd import read_columns, series

SAMPLE = 0.02  # s, the controller's period
ESTIMATE_NAMES = ("u", "v", "w", "phi", "theta")


def _fly(offset: dict[int, float], seconds: float = 2.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The reference model from hover + `offset` under trim inputs, with a saturating lateral step at the end."""
    hover = trim()
    model = ReferenceModel()
    start = hover.state.copy()
    for index, value in offset.items():
        start[index] += value
    model.reset(start)
    n = round(seconds / SAMPLE) + 1
    times = SAMPLE * np.arange(n)
    commanded = np.tile(hover.inputs, (n, 1))
    commanded[-5:, U_LAT] = 0.3  # beyond the 0.175 rad limit
    applied = np.clip(commanded, R50.input_limits[:, 0], R50.input_limits[:, 1])
    states = [model.state]
    for inputs in applied[:-1]:
        states.append(model.step(inputs, n=20))
    return times, np.array(states), commanded, applied


@pytest.fixture(scope="module")
def flight() -> tuple[Trajectory, np.ndarray]:
    times, states, commanded, applied = _fly({PHI: 0.05})
    _, reference_states, _, _ = _fly({PHI: 0.04})

    def columns(names):
        return states[:, [STATE_NAMES.index(name) for name in names]]

    trajectory = Trajectory(
        time=times, state=states, commanded=commanded, applied=applied,
        estimate=columns(ESTIMATE_NAMES) + 0.01, estimate_names=ESTIMATE_NAMES,
        measurement=columns(MEASUREMENT_NAMES), plant="mujoco", design="derived", scenario=None,
    )
    return trajectory, reference_states


@pytest.fixture(scope="module")
def recording(flight, tmp_path_factory):
    trajectory, reference_states = flight
    path = tmp_path_factory.mktemp("rrd") / "flight.rrd"
    assert save_recording(trajectory, {"reference": reference_states}, path, description="test *flight*") == path
    return path, read_columns(path)


def test_the_signals_hold_both_models_on_the_sim_time_timeline(flight, recording):
    trajectory, reference_states = flight
    _, columns = recording
    nanoseconds = np.round(trajectory.time * 1e9).astype(np.int64)
    for entity, expected in [
        ("signals/velocity/mujoco", trajectory.state[:, VELOCITY]),
        ("signals/velocity/reference", reference_states[:, VELOCITY]),
        ("signals/difference/velocity/reference", trajectory.state[:, VELOCITY] - reference_states[:, VELOCITY]),
        ("signals/attitude/reference", reference_states[:, EULER]),
        ("signals/inputs/applied", trajectory.applied),
        ("signals/inputs/commanded", trajectory.commanded),
        ("signals/estimate", trajectory.estimate),
        ("signals/measurement", trajectory.measurement),
    ]:
        times, values = series(columns, entity)
        np.testing.assert_array_equal(times, nanoseconds, err_msg=entity)
        np.testing.assert_array_equal(values, expected, err_msg=entity)  # Scalars are float64: exact
    assert np.abs(trajectory.commanded - trajectory.applied).max() > 0.1  # the test saturates
    times, limits = series(columns, "signals/inputs/upper")
    np.testing.assert_array_equal(times, nanoseconds[[0, -1]])
    np.testing.assert_array_equal(limits, [R50.input_limits[:, 1]] * 2)


def test_series_are_named_by_the_state_layout(recording):
    _, columns = recording
    _, names = columns[("/signals/velocity/reference", "SeriesLines:names")]
    assert names == [["u (reference)", "v (reference)", "w (reference)"]]
    _, names = columns[("/signals/inputs/applied", "SeriesLines:names")]
    assert names == [[f"{name} (applied)" for name in INPUT_NAMES]]


def test_the_pose_is_in_mujocos_z_up_world(flight, recording):
    trajectory, reference_states = flight
    _, columns = recording
    for entity, states in [("world/mujoco", trajectory.state), ("world/reference", reference_states)]:
        times, translation = columns[(f"/{entity}", "Transform3D:translation")]
        assert len(times) == len(trajectory.time)
        expected = [flip_yz(*row) for row in states[:, POSITION]]
        np.testing.assert_allclose(np.array(translation)[:, 0], expected, rtol=1e-6, atol=1e-6)  # float32
        _, quaternion = columns[(f"/{entity}", "Transform3D:quaternion")]
        wxyz = [quaternion_ned_to_mujoco(*euler_to_quaternion(*row)) for row in states[:, EULER]]
        np.testing.assert_allclose(np.array(quaternion)[:, 0], np.array(wxyz)[:, [1, 2, 3, 0]], atol=1e-6)
    for entity in ("world/mujoco/main_rotor", "world/mujoco/thrust", "world/mujoco/tail_rotor", "world/path/mujoco"):
        assert any(key[0] == f"/{entity}" for key in columns), entity
    _, thrust = series(columns, "signals/thrust/mujoco")
    assert thrust[0, 0] == pytest.approx(435.39, rel=1e-3)  # near hover: about m g


def test_description_and_blueprint_are_saved(recording):
    path, columns = recording
    _, text = columns[("/description", "TextDocument:text")]
    assert text[-1][0].startswith("# mjheli flight") and "test *flight*" in text[-1][0]
    _, media = columns[("/description", "TextDocument:media_type")]
    assert media == [["text/markdown"]]
    assert RrdReader(path).blueprints(), "the blueprint store is missing"


def test_log_flight_without_reference_and_to_an_in_memory_stream(flight):
    trajectory, _ = flight
    stream = new_stream()
    log_flight(stream, trajectory, None, description="no reference")
    stream.flush()
    blueprint()  # builds on its own
    for wrong in (np.vstack([trajectory.state, trajectory.state[:1]]), trajectory.state[:0], trajectory.state[:, :-1]):
        with pytest.raises(ValueError, match=r"replays\['reference'\] must have shape \(M, 19\) with 1 <= M <= 101"):
            log_flight(stream, trajectory, {"reference": wrong})
    with pytest.raises(ValueError, match="other plants"):
        log_flight(stream, trajectory, {"mujoco": trajectory.state})


def test_a_replay_that_stopped_early_is_kept_up_to_there_and_marked(flight, tmp_path):
    """A replay of M < N rows (what ReplayDivergedError keeps) is drawn at the flight's first M
    times, with its difference; where it stopped is a warning in `events`, at that sample time,
    and a line of the description. The flight's own signals are whole."""
    trajectory, reference_states = flight
    kept = 40  # the replay followed the flight to t = 0.78 s and stopped at 0.8 s
    path = save_recording(trajectory, {"reference": reference_states[:kept]}, tmp_path / "stopped.rrd")
    columns = read_columns(path)
    nanoseconds = np.round(trajectory.time * 1e9).astype(np.int64)
    for entity, expected in [
        ("signals/velocity/reference", reference_states[:kept, VELOCITY]),
        ("signals/difference/velocity/reference", trajectory.state[:kept, VELOCITY] - reference_states[:kept, VELOCITY]),
        ("signals/velocity/mujoco", trajectory.state[:, VELOCITY]),
    ]:
        times, values = series(columns, entity)
        np.testing.assert_array_equal(times, nanoseconds[: len(expected)], err_msg=entity)
        np.testing.assert_array_equal(values, expected, err_msg=entity)
    times, _ = columns[("/world/reference", "Transform3D:translation")]
    np.testing.assert_array_equal(times, nanoseconds[:kept])
    note = "the reference replay stopped following the flight at t = 0.8 s; recorded up to t = 0.78 s"
    times, text = columns[("/events", "TextLog:text")]
    np.testing.assert_array_equal(times, [nanoseconds[kept]])
    assert text == [[note]]
    assert columns[("/events", "TextLog:level")][1] == [["WARN"]]
    _, description = columns[("/description", "TextDocument:text")]
    assert f"- {note} (see `events`)" in description[-1][0]
