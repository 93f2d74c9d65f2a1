"""The ground in the recording (issue 24): the plane, the skids' contact forces as arrows, the ground
tab's signals and the take-off's figures, read back from a short take-off on the MuJoCo plant; a
flight without a ground logs none of it."""

from __future__ import annotations

import dataclasses
import subprocess

import numpy as np
import pytest

from mjheli.conditions.flight_conditions import Conditions
from mjheli.control.phases import PHASE_NAMES, FlightPlan, Landing, TakeOff, resting_state
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.flights.touchdown import summary_lines, touchdown
from mjheli.physics.frames import flip_yz
from mjheli.physics.params import MODEL_DIR, load_params
from mjheli.physics.state import POSITION
from mjheli.plants.ground import LOADED_CONTACTS, SKID_CONTACTS
from mjheli.plants.registry import make_plant
from mjheli.recording import viewer
from mjheli.recording.flight_recording import CONTACT_ARROW, GROUND_MARGIN, contact_scale, save_recording

from rrd import read_columns, read_views, series

GROUND = 10.0  # m below z = 0
PARAMS = load_params(MODEL_DIR / "r50-flight.toml")
SECONDS = 4.0  # on the skids to the lift-off at 1.78 s, then 2 s of the climb to 1 m


@pytest.fixture(scope="module")
def takeoff():
    """A take-off to 1 m with a landing planned, cut off in the climb: samples on the skids and in the air."""
    plan = FlightPlan(TakeOff(1.0), None, 0.0, Landing())
    return fly_mission(make_plant("mujoco", PARAMS), controller_for("derived", PARAMS), resting_state(GROUND), SECONDS,
                       conditions=Conditions(height=GROUND), plan=plan)


@pytest.fixture(scope="module")
def recorded(takeoff, tmp_path_factory):
    summary = "\n".join(["mjheli fly: a take-off", *(f"  {line}" for line in summary_lines(takeoff))])  # as the command gives it
    path = save_recording(takeoff, None, tmp_path_factory.mktemp("rrd") / "takeoff.rrd", description=summary, params=PARAMS)
    return path, read_columns(path)


def _contacts(flight) -> np.ndarray:
    """How many skid contacts each sample recorded."""
    return (~np.isnan(flight.mission.contact_points[:, :, 0])).sum(axis=1)


def test_the_mission_records_each_skid_contact_and_they_add_up_to_the_load(takeoff):
    """Resting on the skids all four end spheres touch, the points midway into the deflection
    (docs/model.md 18.2); a contact wherever the skids are pressed in (just before the lift-off with
    no force: they rise faster than the springs extend, and a contact does not pull),
    the ground's forces summing to the recorded load; nan in the air."""
    mission = takeoff.mission
    assert mission.contact_points.shape == mission.contact_forces.shape == (len(takeoff.time), SKID_CONTACTS, 3)
    counts = _contacts(takeoff)
    assert counts[0] == LOADED_CONTACTS and counts[-1] == 0
    np.testing.assert_array_equal(counts > 0, mission.height_over_ground < 0.0)
    assert (counts[mission.skid_force > 0.0] > 0).all() and np.isnan(mission.contact_forces[counts == 0]).all()
    depth = 2.0 * (mission.contact_points[0, :, 2] - GROUND)
    np.testing.assert_allclose(depth, -mission.height_over_ground[0], rtol=0, atol=1e-4)  # level: each end pressed in alike
    np.testing.assert_allclose(-np.nansum(mission.contact_forces[:, :, 2], axis=1), mission.skid_force, rtol=1e-12, atol=1e-9)


def test_the_ground_is_a_plane_at_its_height_under_the_path_with_the_3d_grid_on_it(takeoff, recorded):
    path, columns = recorded
    [view] = [view for view in read_views(path) if view["kind"] == "3D"]
    np.testing.assert_array_equal(view["grid"]["plane"], [0.0, 0.0, 1.0, -GROUND])  # z - (-GROUND) = 0
    times, [corners] = columns[("/world/ground", "Mesh3D:vertex_positions")]
    assert times is None  # static
    corners = np.array(corners)
    np.testing.assert_array_equal(corners[:, 2], -GROUND)  # MuJoCo's world is z up
    path = np.array([flip_yz(*row) for row in takeoff.state[:, POSITION]])
    margin = GROUND_MARGIN + path[:, 2].max() + GROUND  # and the path's top height over the ground, the COG's
    np.testing.assert_allclose(corners[:, :2].min(axis=0), path[:, :2].min(axis=0) - margin, rtol=0, atol=1e-5)  # float32
    np.testing.assert_allclose(corners[:, :2].max(axis=0), path[:, :2].max(axis=0) + margin, rtol=0, atol=1e-5)


def test_an_arrow_per_contact_along_its_force_at_every_sample(takeoff, recorded):
    """As many arrows as the sample has contacts (none in the air), from each contact point along
    its force at contact_scale; resting on the skids the four carry the weight, drawn 4 x 0.5 m."""
    _, columns = recorded
    times, origins = columns[("/world/ground/contacts", "Arrows3D:origins")]
    _, vectors = columns[("/world/ground/contacts", "Arrows3D:vectors")]
    np.testing.assert_array_equal(times, np.round(takeoff.time * 1e9).astype(np.int64))
    counts = _contacts(takeoff)
    assert [len(row) for row in origins] == [len(row) for row in vectors] == list(counts)
    mission, flu = takeoff.mission, np.array([1.0, -1.0, -1.0])
    for row in (0, int(np.flatnonzero(counts)[-1])):  # at rest, and the last sample on the skids
        np.testing.assert_allclose(origins[row], mission.contact_points[row, : counts[row]] * flu, rtol=1e-6)
        np.testing.assert_allclose(vectors[row], mission.contact_forces[row, : counts[row]] * flu * contact_scale(PARAMS),
                                   rtol=1e-6, atol=1e-7)
    assert np.sum(np.array(vectors[0])[:, 2]) == pytest.approx(LOADED_CONTACTS * CONTACT_ARROW, rel=0.01)
    assert counts[-1] == 0 and origins[-1] == []


def test_the_ground_tab_plots_the_missions_ground_signals_each_with_its_unit(takeoff, recorded):
    path, columns = recorded
    mission = takeoff.mission
    for name, expected in (("height_over_ground", mission.height_over_ground), ("contact_force", mission.skid_force),
                           ("ground_effect", mission.ground_effect),
                           ("phase", [PHASE_NAMES.index(phase) for phase in mission.phase])):
        times, values = series(columns, f"signals/ground/{name}")
        np.testing.assert_array_equal(times, np.round(takeoff.time * 1e9).astype(np.int64))
        np.testing.assert_array_equal(values[:, 0], expected, err_msg=name)
    assert set(mission.phase) == {"ground", "climb"} and 1.0 < mission.ground_effect.min() < mission.ground_effect.max()
    names = {view["origin"]: view["name"] for view in read_views(path)}
    assert names["signals/ground/height_over_ground"].startswith("height of the skids' lowest point over the ground [m]")
    assert names["signals/ground/contact_force"] == f"the ground's normal force on the skids, summed [N]: the weight m g is " \
                                                    f"{PARAMS.m * PARAMS.g:.0f} N"
    assert names["signals/ground/ground_effect"].endswith("[ratio]: 1 in free air")
    assert names["signals/ground/phase"] == "phase [index]: " + ", ".join(f"{i} {name}" for i, name in enumerate(PHASE_NAMES))


def test_the_description_gives_the_ground_and_the_take_offs_figures(takeoff, recorded):
    _, columns = recorded
    text = columns[("/description", "TextDocument:text")][1][-1][0]
    assert f"- ground: 10 m below z = 0 (grey-green plane); skid contact forces purple arrows, {contact_scale(PARAMS):.3g} m/N" in text
    assert f"- lift-off: at t = {touchdown(takeoff).liftoff_time:.2f} s" in text
    assert "- touchdown: none within the flight" in text
    assert text.count("lift-off") == 1  # once: from the summary, not again from the recording


def test_rerun_verifies_the_recording(recorded):
    path, _ = recorded
    rerun = viewer.find_executable()
    assert rerun is not None, "rerun-sdk ships no rerun executable"
    done = subprocess.run([str(rerun), "rrd", "verify", str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.parametrize("without", ["mission", "conditions"])
def test_a_flight_without_a_ground_logs_no_ground(takeoff, tmp_path, without):
    """No Mission (a flight in the report's conditions), or a Mission flown in no conditions."""
    flight = dataclasses.replace(takeoff, mission=None) if without == "mission" else \
        dataclasses.replace(takeoff, mission=dataclasses.replace(takeoff.mission, conditions=None, phase=None, plan=None))
    path = save_recording(flight, None, tmp_path / "no_ground.rrd", params=PARAMS)
    columns = read_columns(path)
    assert not [entity for entity, _ in columns if entity.startswith(("/world/ground", "/signals/ground"))]
    views = read_views(path)
    assert not [view for view in views if view["origin"].startswith("signals/ground")]
    assert [view["grid"] for view in views if view["kind"] == "3D"] == [None]  # the viewer's own grid, at z = 0
    assert "ground" not in columns[("/description", "TextDocument:text")][1][-1][0]
