"""Campaigns from the ground (issue 24): one judgement of "struck the ground" (the skids, on the
compiled batch as in the mission loop), and landing campaigns (`mjheli campaign --mission`), whose
rows are the flights' touchdowns judged by the issue's limits."""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from mjheli import cli
from mjheli.campaigns import campaign as campaign_module
from mjheli.campaigns.campaign import METADATA_KEY, TOUCHDOWN_COLUMNS, Campaign, run_campaign
from mjheli.campaigns.envelope import Envelope
from mjheli.campaigns.report import summarise
from mjheli.conditions.flight_conditions import Conditions
from mjheli.control.controller import SAMPLE_TIME
from mjheli.control.mission_file import load_mission
from mjheli.control.phases import resting_state, skid_height
from mjheli.errors import GroundError, InputError, ResultsError
from mjheli.flights.batch import fly_batch
from mjheli.flights.flight import initial_state
from mjheli.flights.mission import controller_for, descent_speed, fly_mission
from mjheli.flights.touchdown import LIMITS, Touchdown, exceeded, landing_outcome, touchdown
from mjheli.physics.state import EULER, POSITION, Z
from mjheli.plants.registry import make_plant

GROUND = Conditions().height  # a mission campaign's ground without --height: 10 m below z = 0
# A short hop: take off to 1 m, fly 1 m north, land there; the collective ramps four times as
# fast as the defaults, it climbs at 1 m/s, and the landing settles 0.5 s, flares from 0.6 m to
# its last 0.2 m at 0.2 m/s and waits for no lull, so that a flight takes a few seconds to fly.
HOP = """[[phase]]
kind = "takeoff"
height = 1.0
climb_speed = 1.0
acceleration = 1.0
ramp_rate = 0.2
[[phase]]
kind = "waypoints"
points = [[1.0, 0.0, 1.0]]
[[phase]]
kind = "land"
point = [1.0, 0.0]
settle_time = 0.5
flare_height = 0.6
slow_height = 0.2
touchdown_speed = 0.2
patience = 0.0
ramp_rate = 0.2
"""
HARD = HOP.replace("touchdown_speed = 0.2", "touchdown_speed = 0.8\ndescent_speed = 0.8")  # sinks to the ground at 0.8 m/s


def _mission(tmp_path, text: str = HOP, name: str = "hop.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _alone(campaign: Campaign, flight: int, design: str = "derived"):
    """Flight `flight` of a mission campaign flown by itself, as `mjheli fly --mission` flies one."""
    values, starts, params = campaign.flights_to_fly()
    conditions, seeds = campaign.flight_conditions(values)
    p = params[flight]
    return fly_mission(make_plant("mujoco", p), controller_for(design, p), starts[flight], campaign.duration,
                       conditions=conditions[flight], sensor_seed=int(seeds[flight, 1]),
                       plan=load_mission(campaign.mission, campaign.ground_height))


def _figures(row: dict) -> Touchdown:
    return Touchdown(*(math.nan if row[column] is None else row[column] for column in TOUCHDOWN_COLUMNS.values()))


# --- one judgement of the ground: the skids ---------------------------------------------------------


@pytest.mark.parametrize("offsets", [{"w": 8.0}, {"w": 4.0, "phi": 1.0, "p": 1.0}])
def test_the_batch_judges_the_ground_at_the_skids_where_the_mission_loop_does(offsets):
    """A start sinking (and one rolling) to a ground 1.2 m below: the compiled batch and the campaign's
    Python loop (`_fly_missions`, the reference model's own GroundError at the skids) give the same
    outcome, failed_at within one sample (the batch: the first sample with the skids at or below the
    ground; the loop: the sample within which a step reached it) and the impact speed between the
    batch's descent speeds at the sample before and at the ground."""
    height = 1.2
    campaign = Campaign(flights=1, envelope=Envelope(start={name: (value, value) for name, value in offsets.items()}),
                        designs=("derived",), duration=2.0, cross_check=0.0, height=height)
    (task,) = campaign_module._tasks(campaign, set())
    design = task.designs[0]
    batch = fly_batch(task.starts, 2.0, design, list(task.params), height=height, record=[0])
    loop = campaign_module._fly_missions(task, design, np.array([0]), "reference")
    assert batch.outcome == loop.outcome == ("ground",)
    state = batch.trajectories[0].state
    strike = len(state) - 1
    assert skid_height(height, state[strike, POSITION], *state[strike, EULER][:2]) <= 0.0
    assert skid_height(height, state[strike - 1, POSITION], *state[strike - 1, EULER][:2]) > 0.0
    assert state[strike, Z] < height  # the COG is still above it: the old judgement would have flown on
    assert batch.failed_at[0] == strike * SAMPLE_TIME and loop.failed_at[0] == pytest.approx((strike - 1) * SAMPLE_TIME, abs=1e-12)
    assert batch.impact_speed[0] == descent_speed(state[strike])
    before, at = descent_speed(state[strike - 1]), descent_speed(state[strike])
    assert min(before, at) <= loop.impact_speed[0] <= max(before, at)


def test_a_start_whose_skids_are_in_the_ground_is_refused_as_the_mission_loop_refuses_it():
    """z = 0.7 m over a ground at 1.2 m: the COG is above it, the skids (0.565 m below the COG when
    level, a little more at the trim's attitude) 6.5 cm and more in it."""
    start = initial_state({"z": 0.7})
    expected = r"the flight starts with its skids 0\.06[5-9]\d* m below the ground \(1\.2 m below z = 0\): the ground must lie below"
    with pytest.raises(InputError, match=r"^flight 0: " + expected):
        fly_batch(np.array([start]), 1.0, height=1.2)
    with pytest.raises(InputError, match=r"^" + expected):
        fly_mission(make_plant("reference"), controller_for("derived"), start, 1.0, conditions=Conditions(height=1.2))
    with pytest.raises(InputError, match=r"^start offsets of z up to 0\.7 m reach the ground: the flight starts with its skids 0\.065 m"):
        Campaign(flights=2, envelope=Envelope(start={"z": (0.0, 0.7)}), height=1.2)


# --- the judged limits --------------------------------------------------------------------------------


def test_the_limits_are_the_issue_s_and_at_the_limit_a_landing_is_judged():
    """At most 0.5 m/s down, 0.3 m/s across, 0.5 m from the point; under 2 cm of bounce and 10 deg of lean."""
    at_limit = Touchdown(1.0, 10.0, 0.5, 0.3, 0.5, 0.0199, math.radians(9.99), math.radians(9.99))
    assert exceeded(at_limit) == [] and landing_outcome(at_limit) == "landed"
    assert {name: limit[0] for name, limit in LIMITS.items()} == pytest.approx(
        {"vertical_speed": 0.5, "horizontal_speed": 0.3, "position_error": 0.5, "bounce": 0.02,
         "ground_roll": math.radians(10.0), "ground_pitch": math.radians(10.0)}, rel=0, abs=0)
    hard = Touchdown(1.0, 10.0, 0.51, 0.3, 0.5, 0.02, 0.0, 0.0)
    assert exceeded(hard) == ["vertical speed 0.510 m/s, not at most 0.5 m/s down", "bounce 2.00 cm, not under 2 cm"]
    assert landing_outcome(hard) == "rough landing"
    assert landing_outcome(Touchdown(1.0, *(math.nan,) * 5, 0.0, 0.0)) == "never"


# --- landing campaigns ----------------------------------------------------------------------------------


def test_a_landing_campaign_from_the_cli_is_each_flight_s_touchdown(tmp_path):
    """`mjheli campaign --mission hop.toml`, one flight in a 2 m/s wind with turbulence: its row is the
    touchdown of the same flight flown alone, bit for bit, judged by the limits; the summary gives the
    share landed with its interval and the touchdown figures; the file reads back as this campaign's."""
    mission, out = _mission(tmp_path), tmp_path / "landings.parquet"
    arguments = ["campaign", "--mission", str(mission), "--flights", "1", "--design", "derived", "--condition",
                 "wind_speed=2:2", "--turbulence", "--worst", "1", "--out", str(out)]
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        assert cli.main(arguments) == 0
    table = pq.read_table(out)
    (row,) = table.to_pylist()
    held = json.loads(pq.read_schema(out).metadata[METADATA_KEY])
    assert held["mission"] == {"file": str(mission), "text": HOP} and held["cross_check"] == 0.0 and held["envelope"]["start"] == {}
    campaign = Campaign(flights=1, designs=("derived",), envelope=Envelope(start={}, conditions={"wind_speed": (2.0, 2.0)}),
                        turbulence="wind", mission=str(mission))
    assert campaign.description() == held and campaign.duration == held["duration"] == math.ceil(campaign.duration)
    flight = _alone(campaign, 0)
    figures = touchdown(flight)
    assert dataclasses_equal(_figures(row), figures)
    assert row["outcome"] == landing_outcome(figures) == "landed" and row["judged_by"] == "mujoco"
    assert row["reason"] == (f"touched down within the limits at t = {figures.touchdown_time:.2f} s, {figures.vertical_speed:.3f} m/s "
                             f"down, {figures.horizontal_speed:.3f} m/s across, {figures.position_error:.3f} m from the landing point")
    np.testing.assert_array_equal([row[f"initial_{n}"] for n in ("x", "y", "z")], resting_state(GROUND)[POSITION])
    np.testing.assert_array_equal([row[f"final_{n}"] for n in ("x", "y", "z")], flight.state[-1, POSITION])
    lines = printed.getvalue().splitlines()
    assert lines[2].split()[:5] == ["design", "flights", "landed", "95%", "interval"]
    assert lines[4].split()[:5] == ["derived", "1", "100.00%", "2.50%", "-"]
    assert "touchdown figures (the flights that touched down):" in lines
    down = next(line for line in lines if line.startswith("derived  touchdown, down [m/s]"))
    assert down.split()[-5:] == [f"{figures.vertical_speed:.3g}"] * 3 + ["<=", "0.5"]
    (summary,) = summarise(table)
    assert (summary.goal, summary.recovery, summary.counts["landed"]) == ("landed", 1.0, 1)
    assert summary.touchdown["touchdown_vertical_speed"] == (figures.vertical_speed,) * 3
    # the same command again flies nothing: the file is this campaign's, with its checksum
    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(arguments) == 0
    assert pq.read_table(out).equals(table)


def dataclasses_equal(a: Touchdown, b: Touchdown) -> bool:
    """Field by field, the same floats (NaN equal to NaN)."""
    return all((x == y) or (math.isnan(x) and math.isnan(y)) for x, y in zip(a.__dict__.values(), b.__dict__.values()))


def test_a_touchdown_outside_a_limit_is_a_rough_landing_that_names_it(tmp_path):
    """The hop sinking to the ground at 0.8 m/s: a rough landing whose reason names the vertical speed's limit."""
    campaign = Campaign(flights=1, designs=("derived",), mission=str(_mission(tmp_path, HARD)))
    (row,) = run_campaign(campaign, tmp_path / "hard.parquet", progress=False).to_pylist()
    figures = touchdown(_alone(campaign, 0))
    assert dataclasses_equal(_figures(row), figures) and figures.vertical_speed > 0.5
    assert row["outcome"] == "rough landing"
    assert f"vertical speed {figures.vertical_speed:.3f} m/s, not at most 0.5 m/s down" in row["reason"]


def test_a_ground_strike_outside_the_landing_is_ground_with_its_impact_speed(tmp_path, monkeypatch):
    """A mission flight that raises the mission loop's GroundError is `ground` there, with its speed; its touchdown figures are null."""
    campaign = Campaign(flights=1, designs=("derived",), mission=str(_mission(tmp_path)))
    real = campaign_module.fly_mission

    def striking(plant, **kwargs):
        real(plant, **{**kwargs, "duration": 1.0})
        raise GroundError("the mujoco flight reached the ground", time=1.0, speed=1.5)

    monkeypatch.setattr(campaign_module, "fly_mission", striking)
    (row,) = run_campaign(campaign, tmp_path / "struck.parquet", progress=False).to_pylist()
    assert (row["outcome"], row["failed_at"], row["impact_speed"]) == ("ground", 1.0, 1.5)
    assert all(row[column] is None for column in TOUCHDOWN_COLUMNS.values())


def test_a_changed_mission_file_is_another_campaign(tmp_path):
    """The description holds the file's text: partial results of the hop are refused for the changed hop."""
    mission = _mission(tmp_path)
    before = Campaign(flights=1, designs=("derived",), mission=str(mission))
    out = tmp_path / "r.parquet"
    campaign_module._new_partial_directory(campaign_module.partial_directory(out), before.description())
    mission.write_text(HOP.replace("height = 1.0", "height = 1.5", 1))
    after = Campaign(flights=1, designs=("derived",), mission=str(mission))
    with pytest.raises(ResultsError, match=r"holds partial results of another campaign \(it differs in: (duration, )?mission\)"):
        run_campaign(after, out, progress=False)


BAD = [
    (["--range", "u=-1:1"], "argument --range: a mission campaign starts at rest on its skids: start offsets do not apply"),
    (["--figures", "figs"], "argument --figures: a mission campaign has no start offsets to map the flights over"),
    (["--controller", "pid"], "a mission flies the built-in designs"),
    (["--duration", "5"], "duration 5 s is shorter than the"),
    (["--cross-check", "0.5"], "a mission campaign flies every flight on the MuJoCo plant already"),
]


@pytest.mark.parametrize("arguments, message", BAD)
def test_bad_landing_campaign_arguments_are_one_line_and_exit_2(tmp_path, capsys, arguments, message):
    mission = _mission(tmp_path)
    with pytest.raises(SystemExit) as raised:
        cli.main(["campaign", "--mission", str(mission), "--flights", "2", "--out", str(tmp_path / "x.parquet"), *arguments])
    err = capsys.readouterr().err
    assert raised.value.code == 2 and len(err.splitlines()) == 1 and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hop.toml"]


@pytest.mark.parametrize("text, message", [
    (None, "cannot read the mission file"),
    ('[[phase]]\nkind = "loop"\n', "phase 1: unknown phase kind 'loop'"),
    ('[[phase]]\nkind = "takeoff"\nheight = 1.0\n', "has no land phase: a mission campaign judges its landings"),
])
def test_a_bad_mission_file_is_one_line_and_exit_2(tmp_path, capsys, text, message):
    mission = tmp_path / "m.toml"
    if text is not None:
        mission.write_text(text)
    with pytest.raises(SystemExit) as raised:
        cli.main(["campaign", "--mission", str(mission), "--flights", "2", "--out", str(tmp_path / "x.parquet")])
    err = capsys.readouterr().err
    assert raised.value.code == 2 and len(err.splitlines()) == 1 and message in err and "m.toml" in err, err
