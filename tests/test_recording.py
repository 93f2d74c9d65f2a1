"""The rerun recording: a saved .rrd holds the entities, the sim_time timeline and the trajectory's values."""

from __future__ import annotations

import dataclasses
import itertools
import re
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from mjheli import R50, ReferenceModel, trim
from mjheli.flights.trajectory import Mission, Trajectory
from mjheli.physics.frames import euler_to_quaternion, flip_yz, quaternion_ned_to_mujoco
from mjheli.physics.params import load_params
from mjheli.physics.state import (
    BETA_CR1C,
    BETA_CR1C_DOT,
    BETA_CR1S,
    BETA_CR1S_DOT,
    EULER,
    INPUT_NAMES,
    MEASUREMENT_NAMES,
    PHI,
    POSITION,
    STATE_NAMES,
    U_LAT,
    U_PED,
    VELOCITY,
)
from mjheli.plants.ground import SKID_CONTACTS
from mjheli.recording.flight_recording import log_flight, new_stream, save_recording
from mjheli.recording.layout import DOT_EVERY, input_units, stacked

from rrd import read_columns, read_views, series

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
    commanded[-3:, U_PED] = -450.0  # a spike far beyond the -52 N limit (issue 22)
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
        ("signals/control_rotor_flap/mujoco", trajectory.state[:, [BETA_CR1S, BETA_CR1C]]),
        ("signals/control_rotor_flap_rate/reference", reference_states[:, [BETA_CR1S_DOT, BETA_CR1C_DOT]]),
        *((f"signals/inputs/{name}/applied", trajectory.applied[:, [i]]) for i, name in enumerate(INPUT_NAMES)),
        *((f"signals/inputs/{name}/commanded", trajectory.commanded[:, [i]]) for i, name in enumerate(INPUT_NAMES)),
        ("signals/estimate/velocity", trajectory.estimate[:, :3]),
        ("signals/estimate/attitude", trajectory.estimate[:, 3:5]),
        ("signals/measurement/velocity", trajectory.measurement[:, :3]),
        ("signals/measurement/rates", trajectory.measurement[:, 3:6]),
        ("signals/measurement/attitude", trajectory.measurement[:, 6:7]),
    ]:
        times, values = series(columns, entity)
        np.testing.assert_array_equal(times, nanoseconds, err_msg=entity)
        np.testing.assert_array_equal(values, expected, err_msg=entity)  # Scalars are float64: exact
    assert np.abs(trajectory.commanded - trajectory.applied).max() > 0.1  # the test saturates
    for i, name in enumerate(INPUT_NAMES):
        for bound, limit in zip(("lower", "upper"), R50.input_limits[i]):
            times, limits = series(columns, f"signals/inputs/{name}/{bound}")
            np.testing.assert_array_equal(times, nanoseconds[[0, -1]])
            np.testing.assert_array_equal(limits, [[limit]] * 2)


def test_series_are_named_by_the_state_layout(recording):
    _, columns = recording
    _, names = columns[("/signals/velocity/reference", "SeriesLines:names")]
    assert names == [["u (reference)", "v (reference)", "w (reference)"]]
    for name in INPUT_NAMES:
        _, names = columns[(f"/signals/inputs/{name}/applied", "SeriesLines:names")]
        assert names == [[f"{name} (applied)"]]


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


UNIT = re.compile(r" \[(m|m/s|m/s\^2|rad|rad/s|N)\](: .+)?$")  # "title [unit]" and the series' key


def _hold(trajectory: Trajectory, wind: float) -> Trajectory:
    """`trajectory` as a hold of its start point with ideal sensors, in a steady north wind of `wind` m/s."""
    n = len(trajectory.time)
    point = trajectory.state[0, POSITION]
    mission = Mission(
        air=np.tile([wind, 0.0, 0.0, 0.0, 0.0, 0.0], (n, 1)), gps_position=trajectory.state[:, POSITION],
        gps_velocity=np.zeros((n, 3)), gyro=trajectory.state[:, 9:12], accel=np.zeros((n, 3)), heading=trajectory.state[:, 8],
        asked_velocity=np.zeros((n, 3)), target=np.tile(point, (n, 1)), servo=trajectory.applied, waypoints=point[None, :],
        navigation=None, navigation_covariance=None, sensor_errors=np.zeros((n, 10)), sensors="ideal", conditions=None,
        height_over_ground=np.full(n, 10.0), skid_force=np.zeros(n), contact_points=np.full((n, SKID_CONTACTS, 3), np.nan),
        contact_forces=np.full((n, SKID_CONTACTS, 3), np.nan), ground_effect=np.ones(n), phase=None,
    )
    return dataclasses.replace(trajectory, mission=mission)


def _entities(columns) -> set[str]:
    return {entity.removeprefix("/") for entity, _ in columns}


def _check_views(path, columns) -> list[dict]:
    """The blueprint's views: every time series titled with its unit, every origin with data under it."""
    views = read_views(path)
    entities = _entities(columns)
    for view in views:
        assert any(e == view["origin"] or e.startswith(view["origin"] + "/") for e in entities), view
        if view["kind"] == "TimeSeries":
            assert UNIT.search(view["name"]), view["name"]
    return views


def test_the_blueprint_shows_only_what_was_logged_each_panel_with_its_unit(recording):
    """Still air (issue 22): the states with a difference panel each, the inputs, the rotor and the
    controller; no conditions, sensors, guidance or navigation; no events view when nothing stopped."""
    path, columns = recording
    views = _check_views(path, columns)
    origins = {view["origin"] for view in views}
    assert not any(o.startswith(("signals/conditions", "signals/sensors", "signals/navigation", "signals/guidance")) for o in origins)
    assert "events" not in origins and ("/events", "TextLog:text") not in columns
    for quantity in ("position", "velocity", "attitude", "rates", "control_rotor_flap", "control_rotor_flap_rate"):
        assert {f"signals/{quantity}", f"signals/difference/{quantity}"} <= origins
    names = {view["origin"]: view["name"] for view in views}
    assert names["signals/velocity"] == "velocity [m/s]: u red, v blue, w green; mujoco line, reference dots"
    assert names["signals/control_rotor_flap_rate"].startswith("control-rotor flap rates [rad/s]: beta_CR1s_dot red")
    assert names["signals/inputs/u_ped"].startswith("u_ped [N]: ")
    assert names["signals/estimate/velocity"] == "estimate: velocity [m/s]: u red, v blue, w green"
    [eye] = [view["eye"] for view in views if view["kind"] == "3D"]
    assert eye["look_target"] == pytest.approx(_path_centre(columns), abs=1e-6)


def _path_centre(columns) -> np.ndarray:
    points = np.vstack([np.array(strip) for entity in ("world/path/mujoco", "world/path/reference")
                        for strip in columns[(f"/{entity}", "LineStrips3D:strips")][1][0]])
    return (points.min(axis=0) + points.max(axis=0)) / 2.0


def test_the_replay_is_shown_as_dots_of_a_lighter_shade_of_the_flights_hue(flight, recording):
    """The flight a line, the replay dots every DOT_EVERY samples in a lighter shade, the replay's own
    line logged at every sample but left out of the panel, and the title says which is which."""
    trajectory, reference_states = flight
    path, columns = recording
    views = {view["origin"]: view for view in read_views(path)}
    for quantity in ("velocity", "attitude", "thrust"):
        flight_colors = columns[(f"/signals/{quantity}/mujoco", "SeriesLines:colors")][1][0]
        dots = columns[(f"/signals/{quantity}/reference_dots", "SeriesPoints:colors")][1][0]
        assert all(a != b for a, b in zip(flight_colors, dots)), quantity
        assert f"- signals/{quantity}/reference" in views[f"signals/{quantity}"]["query"]
        assert views[f"signals/{quantity}"]["name"].endswith("mujoco line, reference dots")
    times, dotted = series(columns, "signals/velocity/reference_dots")
    np.testing.assert_array_equal(dotted, reference_states[::DOT_EVERY, VELOCITY])
    np.testing.assert_array_equal(times, np.round(trajectory.time[::DOT_EVERY] * 1e9).astype(np.int64))
    velocity = columns[("/signals/velocity/mujoco", "SeriesLines:colors")][1][0]
    assert columns[("/signals/difference/velocity/reference", "SeriesLines:colors")][1][0] == velocity  # same hue per state
    assert columns[("/world/mujoco/label", "Points3D:labels")][1] == [["mujoco"]]
    assert columns[("/world/reference/label", "Points3D:labels")][1] == [["reference (replay)"]]
    assert columns[("/world/mujoco/label", "Points3D:positions")][1] != columns[("/world/reference/label", "Points3D:positions")][1]


def test_the_commanded_input_is_shown_clipped_and_kept_raw(flight, recording):
    """u_ped commanded to -450 N against +-52 N limits: shown at most one range (104 N) beyond a
    limit, -156 N; the raw value logged unchanged; the raw entity is not in the panel."""
    trajectory, _ = flight
    path, columns = recording
    _, shown = series(columns, "signals/inputs/u_ped/commanded_shown")
    _, raw = series(columns, "signals/inputs/u_ped/commanded")
    np.testing.assert_array_equal(raw[:, 0], trajectory.commanded[:, U_PED])
    assert raw[:, 0].min() == -450.0 and shown[:, 0].min() == -156.0
    np.testing.assert_array_equal(shown[:, 0], np.clip(trajectory.commanded[:, U_PED], -156.0, 156.0))
    _, shown = series(columns, "signals/inputs/u_lat/commanded_shown")
    np.testing.assert_array_equal(shown[:, 0], trajectory.commanded[:, U_LAT])  # 0.3 rad lies within 0.175 + 0.35
    [panel] = [view for view in read_views(path) if view["origin"] == "signals/inputs/u_ped"]
    assert panel["query"] == ["$origin/**", "- signals/inputs/u_ped/commanded"] and "1 x their range" in panel["name"]
    assert columns[("/signals/inputs/u_ped/applied", "SeriesLines:colors")] != columns[("/signals/inputs/u_ped/commanded_shown",
                                                                                          "SeriesLines:colors")]


def test_the_pedal_panel_takes_the_files_unit():
    flight_model = load_params(Path(__file__).parent.parent / "mjheli" / "models" / "r50-flight.toml")
    assert input_units(R50) == ("rad", "rad", "rad", "N") and input_units(flight_model) == ("rad", "rad", "rad", "rad")


def test_a_hold_in_wind_draws_its_p95_error_circle_and_labels_the_wind(flight, tmp_path):
    trajectory, reference_states = flight
    hold = _hold(trajectory, wind=8.0)
    path = save_recording(hold, {"reference": reference_states}, tmp_path / "hold.rrd")
    columns = read_columns(path)
    views = _check_views(path, columns)
    origins = {view["origin"] for view in views}
    assert {"signals/conditions/wind", "signals/guidance/asked_velocity"} <= origins
    assert "signals/conditions/wind_rotation" not in origins and not any(o.startswith("signals/sensors") for o in origins)  # ideal
    distance = np.hypot(*(trajectory.state[:, :2] - trajectory.state[0, :2]).T)
    p95 = np.percentile(distance, 95)
    assert p95 > 0.01  # the test flight drifts
    [[ring]] = columns[("/world/path/hold_error", "LineStrips3D:strips")][1]
    centre = flip_yz(*trajectory.state[0, POSITION])
    np.testing.assert_allclose(np.linalg.norm(np.array(ring)[:, :2] - centre[:2], axis=1), p95, rtol=1e-6)
    assert columns[("/world/path/hold_error", "LineStrips3D:labels")][1] == [[f"p95 = {p95:.2f} m"]]
    assert columns[("/world/wind", "Arrows3D:labels")][1] == [["wind"]]
    assert columns[("/world/path/target", "Points3D:labels")][1] == [["target"]]
    assert columns[("/world/path/waypoints", "Points3D:labels")][1] == [["hold point"]]
    _, plotted = series(columns, "signals/guidance/hold/distance")
    np.testing.assert_allclose(plotted[:, 0], distance, rtol=1e-12, atol=1e-12)
    _, line = series(columns, "signals/guidance/hold/p95")
    np.testing.assert_allclose(line[:, 0], [p95, p95], rtol=1e-12)
    [[circle]] = columns[("/hold/p95", "LineStrips2D:strips")][1]
    np.testing.assert_allclose(np.linalg.norm(np.array(circle), axis=1), p95, rtol=1e-6)
    [[above]] = columns[("/hold/path", "LineStrips2D:strips")][1]
    north_east = trajectory.state[:, :2] - trajectory.state[0, :2]
    np.testing.assert_allclose(np.array(above), np.c_[north_east[:, 1], -north_east[:, 0]], rtol=1e-6, atol=1e-6)  # float32
    assert "hold" in origins


@pytest.mark.parametrize("count", range(1, 16))
def test_a_tab_of_any_size_leaves_no_cell_empty(count):
    """The panels of a tab go into columns whose lengths differ by at most one, in order, all used."""
    columns = stacked(count)
    sizes = [stop - start for start, stop in columns]
    assert columns[0][0] == 0 and columns[-1][1] == count and all(a[1] == b[0] for a, b in itertools.pairwise(columns))
    assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 1 and sizes == sorted(sizes, reverse=True)


def test_the_description_lists_the_commands_summary_first(tmp_path, flight):
    trajectory, _ = flight
    summary = "mjheli fly: case 8, derived design, 2 s on the MuJoCo plant\n  time to hover: 4.34 s\n  samples saturated: u_lat 5%"
    columns = read_columns(save_recording(trajectory, None, tmp_path / "d.rrd", description=summary))
    text = columns[("/description", "TextDocument:text")][1][-1][0]
    lines = text.splitlines()
    assert lines[:6] == ["# mjheli flight", "", "**mjheli fly: case 8, derived design, 2 s on the MuJoCo plant**", "",
                         "- time to hover: 4.34 s", "- samples saturated: u_lat 5%"]
    views = read_views(tmp_path / "d.rrd")
    assert not any(view["origin"].startswith("signals/difference") for view in views)  # no replay, no differences
