"""Campaign outcomes that describe the controller: a flight that comes down to the ground is
`ground` with its impact speed (in a compiled batch too), a flight the reference model cannot
fly past its Euler singularity is judged on the MuJoCo plant, one flight's error in real
conditions is its outcome, and `--record-worst` records the flight the campaign flew."""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from mjheli import cli
from mjheli.campaigns import campaign as campaign_module
from mjheli.campaigns.campaign import METADATA_KEY, Campaign, run_campaign
from mjheli.campaigns.envelope import Envelope
from mjheli.campaigns.report import record_worst, summarise, worst_flights
from mjheli.conditions.flight_conditions import Conditions
from mjheli.control.controller import SAMPLE_TIME, HoverController
from mjheli.control.design import make_design
from mjheli.errors import DivergenceError, GroundError, InputError, NonFiniteError
from mjheli.flights import batch as batch_module
from mjheli.flights.batch import fly_batch
from mjheli.flights.flight import fly, initial_state
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.physics.state import STATE_NAMES, Z
from mjheli.plants.ground import SKID_ENDS, SKID_RADIUS
from mjheli.plants.reference import lowest_skid_point
from mjheli.plants.registry import make_plant

from rrd import read_columns, series

SINKING, CLIMBING, HOVERING = initial_state({"w": 8.0}), initial_state({"w": -8.0}), initial_state({})
WINDY = {"wind_speed": (6.0, 8.0), "wind_direction": (-math.pi, math.pi)}


def _descending(state: np.ndarray) -> float:
    """The NED z velocity of a state: the third row of R_sb (4.8) times the body velocity."""
    u, v, w, phi, theta = state[3], state[4], state[5], state[6], state[7]
    return -math.sin(theta) * u + math.sin(phi) * math.cos(theta) * v + math.cos(phi) * math.cos(theta) * w


def _at_the_ground(states: np.ndarray, height: float) -> int:
    """The first sample whose skids' lowest point is at or below the ground `height` below z = 0."""
    return int(np.flatnonzero([lowest_skid_point(state, SKID_ENDS, SKID_RADIUS) >= height for state in states])[0])


def _columns(table: pa.Table, prefix: str) -> np.ndarray:
    return np.column_stack([table[f"{prefix}_{name}"].to_numpy() for name in STATE_NAMES])


# --- the ground in a compiled batch ---------------------------------------------------------------


def test_a_still_air_flight_that_sinks_to_the_ground_is_ground_with_its_impact_speed():
    """w = 8 m/s down from 1.2 m: the first sample with the skids at or below the ground ends it
    (the COG still above it); its descent speed then is the impact speed, and its summary is of the
    samples up to there."""
    batch = fly_batch(np.array([SINKING, CLIMBING, HOVERING]), 2.0, "derived", height=1.2, record=[0])
    free = fly_batch(np.array([SINKING, CLIMBING, HOVERING]), 2.0, "derived")
    single = fly(make_plant("reference"), HoverController("derived"), SINKING, 2.0)
    ground = _at_the_ground(single.state, 1.2)
    assert 0 < ground < 10 and single.state[ground, Z] < 1.2
    assert batch.outcome == ("ground", "never", "hover") and free.outcome[0] == "hover"
    assert batch.failed_at[0] == ground * SAMPLE_TIME and np.isnan(batch.time_to_hover[0])
    assert batch.impact_speed[0] == pytest.approx(_descending(single.state[ground]), rel=1e-12) and batch.impact_speed[0] > 2.0
    np.testing.assert_array_equal(batch.final[0], single.state[ground])
    np.testing.assert_array_equal(batch.largest[0], np.abs(single.state[: ground + 1]).max(axis=0))
    np.testing.assert_array_equal(batch.saturation[0], (single.applied != single.commanded)[: ground + 1].mean(axis=0))
    recorded = batch.trajectories[0]
    assert len(recorded.time) == ground + 1 and lowest_skid_point(recorded.state[-1], SKID_ENDS, SKID_RADIUS) >= 1.2
    # climbing 1.2 m above the start is no ground strike, and a flight that stays up keeps its bits
    assert batch.largest[1, Z] >= 1.2 and np.isnan(batch.impact_speed[1:]).all()
    for name in ("time_to_hover", "failed_at", "largest", "saturation", "final"):
        np.testing.assert_array_equal(getattr(batch, name)[1:], getattr(free, name)[1:], err_msg=name)


def test_the_ground_is_judged_on_the_mujoco_batch_too():
    batch = fly_batch(np.array([SINKING]), 1.0, "derived", plant="mujoco", height=1.2)
    single = fly(make_plant("mujoco"), HoverController("derived"), SINKING, 1.0)
    ground = _at_the_ground(single.state, 1.2)
    assert batch.outcome == ("ground",) and batch.failed_at[0] == ground * SAMPLE_TIME
    assert batch.impact_speed[0] == pytest.approx(_descending(single.state[ground]), rel=1e-9)


def test_a_flight_whose_single_flight_fails_sooner_is_still_searched_up_to_there(monkeypatch):
    """A MuJoCo flight flown again by itself can stop sooner than in the batch (at MuJoCo's first
    warning): here every single flight longer than 0.5 s fails at 0.5 s, and the strike at 0.36 s
    is still found in the flight up to there."""
    expected = fly_batch(np.array([SINKING]), 2.0, "derived", height=1.2)
    real = batch_module.fly

    def failing_after_half_a_second(plant, controller, start, duration):
        if duration > 0.5:
            real(plant, controller, start, 0.5)
            raise DivergenceError(f"the {plant.name} plant diverged at t = 0.5 s")
        return real(plant, controller, start, duration)

    monkeypatch.setattr(batch_module, "fly", failing_after_half_a_second)
    batch = fly_batch(np.array([SINKING]), 2.0, "derived", height=1.2)
    assert batch.outcome == expected.outcome == ("ground",) and batch.failed_at[0] == expected.failed_at[0] < 0.5
    assert batch.impact_speed[0] == expected.impact_speed[0]


def test_a_start_at_or_below_the_ground_is_refused():
    with pytest.raises(InputError, match=r"flight 1: the flight starts with its skids 1.57 m below the ground \(2 m below z = 0\)"):
        fly_batch(np.array([HOVERING, initial_state({"z": 3.0})]), 1.0, height=2.0)
    with pytest.raises(InputError, match="height must be positive"):
        fly_batch(np.array([HOVERING]), 1.0, height=0.0)
    skids = r"start offsets of z up to 12 m reach the ground: the flight starts with its skids 2.57 m below the ground \(10 m"
    with pytest.raises(InputError, match=skids):
        Campaign(flights=2, envelope=Envelope(start={"z": (0.0, 12.0)}), height=10.0)
    with pytest.raises(InputError, match=skids):
        Campaign(flights=2, envelope=Envelope(start={"z": (0.0, 12.0)}), servos=True)  # the mission loop's ground
    assert Campaign(flights=2, envelope=Envelope(start={"z": (0.0, 12.0)})).ground_height is None  # still air: none


def test_a_ground_strike_in_real_conditions_names_its_time_and_speed():
    plant = make_plant("reference")
    # the reference model stops itself where its skids reach the ground (docs/model.md 18.3), within a sample
    with pytest.raises(GroundError, match=r"the reference model's skids reached the ground \(NED z = 1.2 m\) at t = 0\.\d{4} s, "
                       r"descending at") as raised:
        fly_mission(plant, controller_for("derived"), SINKING, 2.0, conditions=Conditions(height=1.2))
    assert raised.value.time == pytest.approx(plant.time) and lowest_skid_point(plant.state, SKID_ENDS, SKID_RADIUS) >= 1.2
    assert raised.value.speed == pytest.approx(_descending(plant.state), rel=1e-12)


# --- campaigns: the height, the ground and the MuJoCo plant's judgement --------------------------


def test_the_height_reaches_the_flights_and_the_description(tmp_path):
    """`mjheli campaign --height 1.5`: the description holds it and the sinking starts come down
    to the ground 1.5 m below, as fly_batch with that height judges them."""
    out, envelope = tmp_path / "low.parquet", tmp_path / "sinking.toml"
    envelope.write_text("[start]\nw = [7, 9]\nu = [-1, 1]\n")
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        code = cli.main(["campaign", "--flights", "3", "--duration", "1", "--envelope", str(envelope), "--height", "1.5",
                         "--cross-check", "0", "--worst", "0", "--out", str(out)])
    assert code == 0 and "ground" in printed.getvalue().splitlines()[2]
    assert json.loads(pq.read_schema(out).metadata[METADATA_KEY])["height"] == 1.5
    table = pq.read_table(out)
    assert table["outcome"].to_pylist() == ["ground"] * 3
    direct = fly_batch(_columns(table, "initial"), 1.0, "governed", height=1.5)
    np.testing.assert_array_equal(table["failed_at"].to_numpy(), direct.failed_at)
    np.testing.assert_array_equal(table["impact_speed"].to_numpy(), direct.impact_speed)
    for row in table.to_pylist():
        assert row["reason"] == (f"came down to the ground at t = {row['failed_at']:.2f} s, "
                                 f"descending at {row['impact_speed']:.2f} m/s")
        assert row["judged_by"] == "reference" and row["time_to_hover"] is None


@pytest.mark.parametrize(("height", "message"), [("0", "height must be positive"), ("ten", "cannot read 'ten' as a number")])
def test_a_bad_height_exits_2_before_anything_flies(height, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as raised:
        cli.main(["campaign", "--flights", "2", "--height", height, "--out", str(tmp_path / "x.parquet")])
    assert raised.value.code == 2 and message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_a_singular_flight_is_flown_again_on_mujoco_and_judged_there(tmp_path):
    """Starts pitched up near theta = pi/2 meet the reference model's singularity within 0.2 s: each
    row is the MuJoCo batch's flight of that start, `judged_by` says so, and the summary counts
    no singular flight but three judged on MuJoCo."""
    pitched = Campaign(flights=3, envelope=Envelope(start={"theta": (1.35, 1.45), "q": (0.8, 1.2)}), designs=("derived",),
                       duration=1.0, cross_check=0.0, chunk_size=3)
    table = run_campaign(pitched, tmp_path / "pitched.parquet", progress=False)
    starts = _columns(table, "initial")
    design = make_design("derived")
    reference = fly_batch(starts, 1.0, design, height=pitched.ground_height)
    assert reference.outcome == ("singular",) * 3 and (reference.failed_at < 0.2).all()
    mujoco = fly_batch(starts, 1.0, design, plant="mujoco", height=pitched.ground_height)
    assert table["judged_by"].to_pylist() == ["mujoco"] * 3
    assert table["outcome"].to_pylist() == list(mujoco.outcome) and "singular" not in mujoco.outcome
    np.testing.assert_array_equal(_columns(table, "final"), mujoco.final)
    for row, met in zip(table.to_pylist(), reference.failed_at):
        assert row["reason"].endswith(f"; on the MuJoCo plant, as the reference model met the 3-2-1 Euler singularity at "
                                      f"t = {met:.2f} s")
    (summary,) = summarise(table)
    assert summary.counts["singular"] == 0 and summary.judged_on_mujoco == 3


def test_a_campaign_in_real_conditions_flies_on_past_one_flight_that_raises(tmp_path, monkeypatch):
    """A NonFiniteError of flight 1 (raised 0.4 s into its flight) is that flight's outcome,
    `diverged` at 0.4 s; the other flights are the ones an undisturbed campaign flies."""
    gusty = Campaign(flights=3, seed=2, envelope=Envelope(start={"u": (-2.0, 2.0)}, conditions=WINDY), duration=1.0,
                     cross_check=0.0, chunk_size=3)
    undisturbed = run_campaign(gusty, tmp_path / "undisturbed.parquet", progress=False)
    _, starts, _ = gusty.flights_to_fly()
    real = campaign_module.fly_mission

    def failing(plant, *, initial_state, duration, **kwargs):
        if np.array_equal(initial_state, starts[1]):
            real(plant, initial_state=initial_state, duration=0.4, **kwargs)
            raise NonFiniteError("wind_n is not finite")
        return real(plant, initial_state=initial_state, duration=duration, **kwargs)

    monkeypatch.setattr(campaign_module, "fly_mission", failing)
    table = run_campaign(gusty, tmp_path / "disturbed.parquet", progress=False)
    row = table.to_pylist()[1]
    assert (row["outcome"], row["failed_at"], row["reason"]) == ("diverged", 0.4, "the state stopped being finite at t = 0.40 s")
    others = pa.array([0, 2])
    assert table.take(others).equals(undisturbed.take(others))


def test_a_ground_strike_in_real_conditions_is_ground_with_its_impact_speed(tmp_path):
    sinking = Campaign(flights=2, envelope=Envelope(start={"w": (7.0, 9.0)}, conditions=WINDY), duration=1.0, cross_check=0.0,
                       height=1.5)
    table = run_campaign(sinking, tmp_path / "sinking.parquet", progress=False)
    conditions, seeds = sinking.flight_conditions(sinking.flights_to_fly()[0])
    _, starts, _ = sinking.flights_to_fly()
    for i, row in enumerate(table.to_pylist()):
        with pytest.raises(GroundError) as raised:
            fly_mission(make_plant("reference"), controller_for("governed"), starts[i], 1.0, conditions=conditions[i],
                        sensor_seed=int(seeds[i, 1]))
        assert conditions[i].height == 1.5
        assert (row["outcome"], row["impact_speed"]) == ("ground", raised.value.speed)
        # the campaign's failed_at is the sample within which it struck (the reference model stops at its step)
        assert row["failed_at"] == pytest.approx(math.floor(raised.value.time / SAMPLE_TIME + 1e-9) * SAMPLE_TIME, abs=1e-12)


# --- --record-worst: the flight the campaign flew ---------------------------------------------------


@pytest.fixture(scope="module")
def windy_campaign(tmp_path_factory):
    """Sinking starts in 6-8 m/s of wind, 1.5 m above the ground: (the campaign, its table)."""
    sinking = Campaign(flights=3, seed=3, envelope=Envelope(start={"w": (4.0, 9.0), "u": (-3.0, 3.0)}, conditions=WINDY),
                       duration=2.0, cross_check=0.0, height=1.5)
    return sinking, run_campaign(sinking, tmp_path_factory.mktemp("windy") / "windy.parquet", progress=False)


def test_record_worst_flies_the_worst_flight_in_its_wind_and_reproduces_its_row(windy_campaign, tmp_path):
    sinking, table = windy_campaign
    worst = worst_flights(table, 1)
    (row,) = worst.to_pylist()
    assert row["outcome"] == "ground"
    (line,) = record_worst(worst, sinking, tmp_path)
    path = tmp_path / f"flight-{row['flight']}-governed.rrd"
    assert line == f"  flight {row['flight']} (governed): {path}"  # nothing about a re-flight that ended otherwise
    columns = read_columns(path)
    times, _ = series(columns, "signals/velocity/reference")
    last = round(row["failed_at"] / SAMPLE_TIME) - 1  # the sample before the one at the ground
    assert len(times) == last + 1 and times[-1] == round(last * SAMPLE_TIME * 1e9)
    _, air = series(columns, "signals/conditions/wind")
    wind = (row["condition_wind_speed"] * math.cos(row["condition_wind_direction"]),
            row["condition_wind_speed"] * math.sin(row["condition_wind_direction"]))
    np.testing.assert_allclose(air[0, :2], wind, rtol=1e-6)


def test_record_worst_says_when_the_flight_flown_again_ends_otherwise_and_still_saves_it(windy_campaign, tmp_path):
    sinking, table = windy_campaign
    worst = worst_flights(table, 1)
    moved = worst.set_column(worst.schema.get_field_index("failed_at"), "failed_at", pc.add(worst["failed_at"], 0.5))
    (line,) = record_worst(moved, sinking, tmp_path)
    (row,) = worst.to_pylist()
    assert line.endswith(f"(flown again it ended ground at {row['failed_at']:.2f} s, not ground at "
                         f"{row['failed_at'] + 0.5:.2f} s as in the campaign)")
    assert (tmp_path / f"flight-{row['flight']}-governed.rrd").stat().st_size > 10_000


def test_record_worst_flies_a_flight_judged_on_mujoco_there(tmp_path):
    pitched = Campaign(flights=1, envelope=Envelope(start={"theta": (1.35, 1.45), "q": (0.8, 1.2)}), designs=("derived",),
                       duration=0.6, cross_check=0.0)
    table = run_campaign(pitched, tmp_path / "pitched.parquet", progress=False)
    (line,) = record_worst(table, pitched, tmp_path)
    assert line == f"  flight 0 (derived): {tmp_path / 'flight-0-derived.rrd'}"
    assert len(series(read_columns(tmp_path / "flight-0-derived.rrd"), "signals/velocity/mujoco")[0]) == 31
