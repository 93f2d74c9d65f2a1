"""Campaigns: rows that are the batch's flights, chunks that do not change a bit, resuming after an
interruption or a kill, and the refusals that keep results from being mixed or lost."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import time
import warnings

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest

from mjheli import R50, trim
from mjheli.campaigns import campaign
from mjheli.campaigns.campaign import METADATA_KEY, Campaign, checksum_path, lock_path, partial_directory, run_campaign
from mjheli.campaigns.envelope import Envelope
from mjheli.conditions.sensors import sensor_spec
from mjheli.errors import InputError, ResultsError
from mjheli.flights.batch import fly_batch
from mjheli.flights.flight import time_to_hover
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.physics.state import INPUT_NAMES, STATE_NAMES
from mjheli.plants.registry import make_plant

SMALL = Campaign(flights=24, seed=5, designs=("derived", "paper"), duration=3.0, cross_check=0.25, chunk_size=8)
COLUMNS = (
    ["flight", "design"] + [f"start_{n}" for n in ("u", "v", "w", "phi", "theta", "psi", "p", "q", "r")]
    + ["outcome", "reason", "judged_by", "time_to_hover", "failed_at", "impact_speed"] + [f"largest_{n}" for n in STATE_NAMES]
    + [f"saturation_{n}" for n in INPUT_NAMES] + [f"final_{n}" for n in STATE_NAMES] + [f"initial_{n}" for n in STATE_NAMES]
    + ["mujoco_outcome", "mujoco_time_to_hover"]
)


def _interrupt(task):
    """A fly_chunk that is interrupted (Ctrl-C) before it flies anything."""
    raise KeyboardInterrupt


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """SMALL flown once: (its file, its table)."""
    path = tmp_path_factory.mktemp("campaign") / "small.parquet"
    return path, run_campaign(SMALL, path, progress=False)


def test_rows_are_flights_by_design_with_every_column(small):
    path, table = small
    assert table.column_names == COLUMNS
    assert table.num_rows == 2 * SMALL.flights
    assert table["flight"].to_pylist() == [i for i in range(SMALL.flights) for _ in range(2)]
    assert table["design"].to_pylist() == ["derived", "paper"] * SMALL.flights
    assert pq.read_table(path).equals(table)
    assert json.loads(pq.read_schema(path).metadata[METADATA_KEY]) == SMALL.description()
    assert not partial_directory(path).exists()


def test_each_row_is_the_batch_flight_of_its_start(small):
    _, table = small
    values = SMALL.envelope.sample(SMALL.flights, SMALL.seed)
    starts = SMALL.envelope.starts(values, trim(R50).state)
    derived = table.filter(pc.equal(table["design"], "derived"))
    np.testing.assert_array_equal(np.column_stack([derived[f"initial_{n}"].to_numpy() for n in STATE_NAMES]), starts)
    np.testing.assert_array_equal(derived["start_psi"].to_numpy(), values[:, 5])
    direct = fly_batch(starts, SMALL.duration, "derived", height=SMALL.height)
    # the flights the reference model flew to their end (the singular ones are judged on MuJoCo: test_campaign_outcomes.py)
    judged = np.array(derived["judged_by"].to_pylist()) == "reference"
    assert judged.tolist() == [outcome != "singular" for outcome in direct.outcome] and 0 < judged.sum() < len(judged)
    derived, direct = derived.filter(judged), fly_batch(starts[judged], SMALL.duration, "derived", height=SMALL.height)
    assert derived["outcome"].to_pylist() == list(direct.outcome)
    np.testing.assert_array_equal(derived["time_to_hover"].to_numpy(zero_copy_only=False), direct.time_to_hover)
    np.testing.assert_array_equal(np.column_stack([derived[f"final_{n}"].to_numpy() for n in STATE_NAMES]), direct.final)
    for row, outcome in zip(derived.to_pylist(), direct.outcome):
        assert row["reason"].startswith(campaign.REASONS[outcome])
        assert (row["time_to_hover"] is None) == (outcome != "hover")


def test_the_cross_check_flies_the_chosen_share_again_on_mujoco(small):
    _, table = small
    chosen = SMALL.cross_checked()
    assert len(chosen) == 6 and len(set(chosen)) == 6
    np.testing.assert_array_equal(chosen, Campaign(flights=24, seed=5, cross_check=0.25).cross_checked())
    derived = table.filter(pc.equal(table["design"], "derived"))
    checked = [i for i, o in enumerate(derived["mujoco_outcome"].to_pylist()) if o is not None]
    assert checked == list(chosen)
    starts = SMALL.envelope.starts(SMALL.envelope.sample(SMALL.flights, SMALL.seed), trim(R50).state)
    again = fly_batch(starts[chosen], SMALL.duration, "derived", plant="mujoco", height=SMALL.height)
    assert [derived["mujoco_outcome"][int(i)].as_py() for i in chosen] == list(again.outcome)


def test_chunking_does_not_change_a_bit(small, tmp_path):
    _, table = small
    for size in (5, 24):
        other = run_campaign(dataclasses.replace(SMALL, chunk_size=size), tmp_path / f"c{size}.parquet", progress=False)
        assert other.replace_schema_metadata(None).equals(table.replace_schema_metadata(None))


def test_parameter_spreads_fly_the_scaled_aircraft_with_the_nominal_design(tmp_path):
    spread = Campaign(flights=6, envelope=Envelope(start={"u": (-3.0, 3.0)}, parameters={"m": (-0.2, 0.2)}), duration=2.0,
                      cross_check=0.0, chunk_size=6)
    table = run_campaign(spread, tmp_path / "spread.parquet", progress=False)
    spreads = table["spread_m"].to_numpy()
    assert np.all((spreads >= -0.2) & (spreads <= 0.2)) and len(set(spreads)) == 6
    _, starts, params = spread.flights_to_fly()
    assert [p.m for p in params] == list(R50.m * (1.0 + spreads))
    direct = fly_batch(starts, 2.0, spread.made_designs()[0], list(params))
    np.testing.assert_array_equal(np.column_stack([table[f"final_{n}"].to_numpy() for n in STATE_NAMES]), direct.final)


def test_an_interrupted_campaign_resumes_to_the_identical_file(small, tmp_path, monkeypatch):
    path = tmp_path / "resumed.parquet"
    real, calls = campaign.fly_chunk, []

    def interrupted(task):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(task.index)
        return real(task)

    monkeypatch.setattr(campaign, "fly_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(SMALL, path, progress=False)
    kept = sorted(p.name for p in partial_directory(path).iterdir())
    assert kept == ["campaign.json", "chunk-000000.json", "chunk-000000.parquet", "chunk-000001.json", "chunk-000001.parquet"]
    assert not path.exists() and not lock_path(path).exists()

    monkeypatch.setattr(campaign, "fly_chunk", lambda task: calls.append(task.index) or real(task))
    run_campaign(SMALL, path, progress=False)
    assert calls == [0, 1, 2]  # only the missing chunk was flown again
    assert path.read_bytes() == small[0].read_bytes()
    assert not partial_directory(path).exists()
    assert checksum_path(path).read_text() == f"{hashlib.sha256(path.read_bytes()).hexdigest()}  {path.name}\n"


def test_a_complete_file_of_the_same_campaign_is_not_flown_again(small, monkeypatch):
    monkeypatch.setattr(campaign, "fly_chunk", lambda task: pytest.fail("flew a finished campaign again"))
    assert run_campaign(SMALL, small[0], progress=False).equals(small[1])


def test_partial_results_of_another_campaign_are_refused_and_kept(tmp_path, monkeypatch):
    path = tmp_path / "mixed.parquet"
    monkeypatch.setattr(campaign, "fly_chunk", _interrupt)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(SMALL, path, progress=False)
    other = dataclasses.replace(SMALL, seed=6, duration=4.0)
    with pytest.raises(ResultsError, match=r"another campaign \(it differs in: duration, seed\).*delete the directory"):
        run_campaign(other, path, progress=False)
    assert (partial_directory(path) / "campaign.json").exists()


def test_an_unreadable_partial_chunk_is_set_aside_and_flown_again(small, tmp_path, monkeypatch):
    path = tmp_path / "broken.parquet"
    real = campaign.fly_chunk
    monkeypatch.setattr(campaign, "fly_chunk", lambda task: real(task) if task.index < 2 else _interrupt(task))
    with pytest.raises(KeyboardInterrupt):
        run_campaign(SMALL, path, progress=False)
    chunk = partial_directory(path) / "chunk-000001.parquet"
    chunk.write_bytes(b"not parquet")
    monkeypatch.undo()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_campaign(SMALL, path, progress=False)
    notes = [str(w.message) for w in caught if issubclass(w.category, campaign.CampaignWarning)]
    assert len(notes) == 2, notes
    assert notes[0].endswith("chunk-000001.parquet cannot be trusted (its SHA-256 is not the one recorded when it was written): "
                             "set aside as chunk-000001.parquet.bad and chunk-000001.json.bad; flying its chunk again")
    assert notes[1].startswith("the results are complete;") and "(chunk-000001.json.bad, chunk-000001.parquet.bad)" in notes[1]
    assert path.read_bytes() == small[0].read_bytes()
    assert (partial_directory(path) / "chunk-000001.parquet.bad").read_bytes() == b"not parquet"


def test_an_unwritable_target_is_refused_before_flying(tmp_path, monkeypatch):
    monkeypatch.setattr(campaign, "fly_chunk", lambda task: pytest.fail("flew with nowhere to write"))
    with pytest.raises(ResultsError, match=r"cannot write the results to .*does not exist"):
        run_campaign(SMALL, tmp_path / "missing" / "out.parquet", progress=False)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"flights": 0}, "flights must be a whole number >= 1"),
        ({"sampler": "halton"}, "sampler must be one of"),
        ({"designs": ("derived", "derived")}, "each design or controller once"),
        ({"designs": ("lqg",)}, "unknown design"),
        ({"duration": 0.01}, "sample"),
        ({"cross_check": 1.5}, "share of the flights"),
    ],
)
def test_bad_campaigns_are_refused(change, message):
    with pytest.raises(InputError, match=message):
        dataclasses.replace(SMALL, **change)


def test_a_worker_with_other_software_is_refused(small):
    task = next(campaign._tasks(SMALL, set()))
    other = dataclasses.replace(task, software={**task.software, "numba": "0.1"})
    with pytest.raises(ResultsError, match="install the same versions on every worker"):
        campaign.fly_chunk(other)


@pytest.mark.slow
def test_the_judged_command_writes_1000_rows_and_resumes_after_a_kill_to_the_same_file(tmp_path):
    """`mjheli campaign --flights 1000 --seed 1 --out FILE.parquet`, killed once chunks are on
    disk and run again, gives the file of an uninterrupted run."""
    command = [sys.executable, "-m", "mjheli.cli", "campaign", "--flights", "1000", "--seed", "1", "--worst", "0"]
    whole, killed = tmp_path / "whole.parquet", tmp_path / "killed.parquet"
    subprocess.run([*command, "--out", str(whole)], check=True, capture_output=True, timeout=600)
    table = pq.read_table(whole)
    assert table.num_rows == 1000 and table.column_names == COLUMNS
    assert set(table["outcome"].to_pylist()) <= set(campaign.OUTCOMES)

    process = subprocess.Popen([*command, "--out", str(killed)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    partial = partial_directory(killed)
    deadline = time.monotonic() + 300
    while len(list(partial.glob("chunk-*.parquet"))) < 2 and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert 2 <= len(list(partial.glob("chunk-*.parquet"))) < 4 and not killed.exists()
    subprocess.run([*command, "--out", str(killed)], check=True, capture_output=True, timeout=600)
    assert killed.read_bytes() == whole.read_bytes()


def test_another_file_at_the_target_is_replaced_only_by_the_complete_results(tmp_path, monkeypatch):
    path = tmp_path / "taken.parquet"
    path.write_text("someone else's notes")
    tiny = Campaign(flights=3, duration=0.2, cross_check=0.0)
    monkeypatch.setattr(campaign, "fly_chunk", _interrupt)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(tiny, path, progress=False)
    assert path.read_text() == "someone else's notes"
    monkeypatch.undo()
    assert run_campaign(tiny, path, progress=False).equals(pq.read_table(path))


def test_a_campaign_in_real_conditions_ranges_over_wind_and_seeds_each_flight(tmp_path):
    """Wind speed and direction as envelope dimensions, turbulence, sensors and servos for every
    flight with its own seeds: the columns say what each flight met, the seeds are reproducible,
    and the flights are mjheli.flights.mission's (a flight re-flown by hand gives the same outcome)."""
    envelope = Envelope(start={"u": (-2.0, 2.0)}, conditions={"wind_speed": (0.0, 6.0), "wind_direction": (-math.pi, math.pi)})
    campaign = Campaign(flights=4, seed=5, envelope=envelope, turbulence="wind", sensors="rtk", servos=True,
                        duration=4.0, cross_check=0.0, chunk_size=2)
    assert campaign.real_conditions
    table = run_campaign(campaign, tmp_path / "gusty.parquet", progress=False)
    assert table.num_rows == 4
    for name in ("condition_wind_speed", "condition_wind_direction", "turbulence_seed", "sensor_seed"):
        assert name in table.column_names, name
    speeds = table["condition_wind_speed"].to_numpy()
    assert ((speeds >= 0.0) & (speeds <= 6.0)).all() and len(set(table["sensor_seed"].to_pylist())) == 4
    conditions, seeds = campaign.flight_conditions(campaign.flights_to_fly()[0])
    np.testing.assert_array_equal(seeds[:, 1], table["sensor_seed"].to_numpy())
    flight = 1
    wind = conditions[flight].wind
    assert math.hypot(wind.north, wind.east) == pytest.approx(speeds[flight], rel=1e-12)
    _, starts, _ = campaign.flights_to_fly()
    again = fly_mission(make_plant("reference"), controller_for("governed", R50, sensor_spec("rtk")), starts[flight], 4.0,
                        conditions=conditions[flight], sensors=sensor_spec("rtk"), sensor_seed=int(seeds[flight, 1]))
    expected = time_to_hover(again)
    assert table["time_to_hover"][flight].as_py() == (None if expected is None else pytest.approx(expected))


def test_envelope_conditions_are_checked():
    with pytest.raises(InputError, match="unknown condition 'gusts'"):
        Envelope(conditions={"gusts": (0, 1)})
    with pytest.raises(InputError, match="a speed is not negative"):
        Envelope(conditions={"wind_speed": (-1, 1)})
    with pytest.raises(InputError, match="nosuch"):
        Campaign(flights=1, sensors="nosuch")
