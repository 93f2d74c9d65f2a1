"""Campaigns with a sensor fault dimension (mjheli.campaigns.campaign, `--fault`): the range's syntax, one fault
drawn per flight, the detection columns of the rows, the summary, and a changed fault range that does not resume."""

from __future__ import annotations

import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from mjheli import cli
from mjheli.campaigns.campaign import METADATA_KEY, Campaign, completed
from mjheli.campaigns.envelope import DEFAULT_START_RANGES, Envelope
from mjheli.conditions.sensor_faults import FaultRange, SensorFault, parse_fault_range
from mjheli.errors import InputError

FAULT = "compass,gps=stuck@1..1.5"
# hover from trim (every start offset fixed at 0), 3 s, rtk: what a fault alone does
AT_TRIM = [argument for name in DEFAULT_START_RANGES for argument in ("--range", f"{name}=0:0")]
CAMPAIGN = ["campaign", "--flights", "2", "--duration", "3", "--sensors", "rtk", "--cross-check", "0", "--worst", "0", *AT_TRIM]


def test_parse_a_fault_range():
    fault = parse_fault_range("compass, gps_north=bias:0.05..0.5@10..20")
    assert fault == FaultRange(("compass", "gps_north"), "bias", (0.05, 0.5), (10.0, 20.0))
    assert parse_fault_range(fault.label) == fault
    dropout = parse_fault_range("gps=dropout@12+15")  # a bound alone fixes it
    assert (dropout.onset, dropout.length, dropout.size) == ((12.0, 12.0), 15.0, (0.0, 0.0))
    assert dropout.label == "gps=dropout@12..12+15"


@pytest.mark.parametrize("text, words", [
    ("compass=bias:0.1..0.2", "CHANNEL"), ("compass=bias:a..0.2@1..2", "must be numbers"), ("compass=melt@1..2", "unknown fault kind"),
    ("compass,compass=stuck@1..2", "each channel once"), ("compass=bias:0.2..0.1@1..2", "must not exceed"),
    ("compass=bias:-0.1..0.1@1..2", "spans 0"), ("gps=bias:1..2@1..2", "one of its axes"),
    ("compass=stuck@0..2", "after the flight's first"),
    ("compass=stuck:1..2@1..2", "takes no size"),
])
def test_bad_fault_ranges_are_named(text, words):
    with pytest.raises(InputError, match=words):
        parse_fault_range(text)


def test_one_fault_per_flight_from_the_campaign_seed():
    campaign = Campaign(flights=200, sensors="rtk", duration=30.0, fault=parse_fault_range("compass,gyro_p=bias:0.1..0.3@5..10+4"))
    faults = campaign.flight_faults()
    assert faults == campaign.flight_faults() and len(faults) == 200
    assert {fault.channel for fault in faults} == {"compass", "gyro_p"}
    assert all(0.1 <= fault.size <= 0.3 and 5.0 <= fault.start <= 10.0 and fault.end == pytest.approx(fault.start + 4.0)
               for fault in faults)
    assert Campaign(flights=200, sensors="rtk", duration=30.0).flight_faults() is None
    # the fault's stream is its own: the sample and the turbulence and sensor seeds stay as without a fault
    plain = Campaign(flights=200, sensors="rtk", duration=30.0)
    assert np.array_equal(plain.flights_to_fly()[0], campaign.flights_to_fly()[0])
    assert np.array_equal(plain.flight_conditions(plain.flights_to_fly()[0])[1],
                          campaign.flight_conditions(campaign.flights_to_fly()[0])[1])


def test_a_fault_range_needs_sensors_and_onsets_within_the_flight():
    with pytest.raises(InputError, match="give sensors"):
        Campaign(flights=2, fault=parse_fault_range(FAULT))
    with pytest.raises(InputError, match="reach the flights' end"):
        Campaign(flights=2, sensors="rtk", duration=1.2, fault=parse_fault_range(FAULT))


def _refused(arguments: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as exit:
        cli.main(arguments)
    assert exit.value.code == 2
    stderr = capsys.readouterr().err
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) <= 2  # argparse's usage line, then the error
    return stderr.strip().splitlines()[-1]


def test_the_cli_refuses_a_bad_fault_range_in_one_line(capsys):
    assert "unknown fault kind 'melt'" in _refused([*CAMPAIGN, "--fault", "compass=melt@1..2"], capsys)
    assert "CHANNEL[,CHANNEL...]=KIND" in _refused([*CAMPAIGN, "--fault", "compass=stuck"], capsys)
    no_sensors = [argument for argument in CAMPAIGN if argument not in ("--sensors", "rtk")]
    assert "give sensors" in _refused([*no_sensors, "--fault", FAULT], capsys)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """Two 3 s hovers from trim, each with its channel stuck from 1 to 1.5 s on, flown by the CLI."""
    out = tmp_path_factory.mktemp("faults") / "faults.parquet"
    printed = []
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cli, "_print", printed.append)
        assert cli.main([*CAMPAIGN, "--fault", FAULT, "--out", str(out)]) == 0
    return out, "\n".join(printed)


def test_the_rows_say_which_fault_and_how_fast_it_was_found(flown):
    out, printed = flown
    table = pq.read_table(out)
    rows = table.to_pylist()
    campaign = Campaign(flights=2, duration=3.0, sensors="rtk", cross_check=0.0, envelope=Envelope(start=dict.fromkeys(
        DEFAULT_START_RANGES, (0.0, 0.0))), fault=parse_fault_range(FAULT))
    for row, fault in zip(rows, campaign.flight_faults()):  # the CLI's flights are the Python campaign's
        assert SensorFault(row["fault_channel"], row["fault_kind"], row["fault_size"], row["fault_onset"], row["fault_end"]) == fault
        assert math.isinf(row["fault_end"]) and 1.0 <= row["fault_onset"] <= 1.5
        # a stuck channel repeats itself: the frozen test at the third equal reading (compass: 2 samples) or fix (gps: 2 fixes of
        # 0.1 s, each 0.12 s late, the first at most a fix period after the onset)
        assert row["fault_detected"] and row["fault_isolated"], row
        assert 0.0 <= row["fault_delay"] <= (0.04 + 1e-9 if row["fault_channel"] == "compass" else 0.1 + 0.2 + 0.12 + 1e-9), row
        assert row["fault_false_alarms"] == 0 and row["outcome"] == "hover"
    assert completed(out, campaign.description()) is not None  # the same campaign: its file, complete
    other = Campaign(**{**{f: getattr(campaign, f) for f in ("flights", "duration", "sensors", "cross_check", "envelope")},
                        "fault": parse_fault_range("compass,gps=stuck@1..1.4")})
    assert other.description()["fault"] != campaign.description()["fault"]
    assert completed(out, other.description()) is None  # a changed fault range is another campaign
    assert b'"fault"' in pq.read_schema(out).metadata[METADATA_KEY]
    assert f"sensor faults ({FAULT}):" in printed
    summary = printed.split(f"sensor faults ({FAULT}):")[1]
    for channel in {row["fault_channel"] for row in rows}:
        assert any(line.split()[:2] == ["governed", channel] for line in summary.splitlines())
