"""A campaign's summary, worst flights, figures and the `mjheli campaign` command, on hand-made
tables whose answers are known and on a small real campaign."""

from __future__ import annotations

import contextlib
import io
import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from mjheli import cli
from mjheli.campaigns.campaign import partial_directory
from mjheli.campaigns.figures import SHARE_CLASSES, SHARE_LABELS, recovery_map, share_class, write_figures
from mjheli.campaigns.report import CONFIDENCE, format_summary, summarise, summary_rows, worst_flights
from mjheli.control.design import DESIGNS


def _table(outcomes, times, designs=None, mujoco=None, judged_by=None, **columns):
    n = len(outcomes)
    return pa.table({
        "flight": pa.array(range(n), pa.int64()), "design": designs or ["d"] * n, "outcome": outcomes,
        "judged_by": judged_by or ["reference"] * n, "time_to_hover": pa.array(times, pa.float64()),
        "mujoco_outcome": pa.array(mujoco or [None] * n, pa.string()), **columns,
    })


def test_summary_counts_shares_and_times():
    outcomes = ["hover"] * 6 + ["never", "singular", "diverged", "hover"]
    times = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, None, None, None, 10.0]
    mujoco = [None, "hover", None, None, None, None, "hover", "never", None, None]
    (summary,) = summarise(_table(outcomes, times, mujoco=mujoco))
    assert summary.flights == 10 and summary.recovery == 0.7
    assert summary.counts == {"hover": 7, "never": 1, "diverged": 1, "ground": 0, "rotor": 0, "singular": 1, "controller": 0}
    assert summary.judged_on_mujoco == 0
    assert summary.median_time_s == 4.0
    assert summary.p95_time_s == pytest.approx(np.percentile([1, 2, 3, 4, 5, 6, 10], 95))
    assert (summary.cross_checked, summary.cross_check_agree) == (3, 1)
    # Clopper-Pearson: the interval's ends are where the binomial tails hold (1 - CONFIDENCE) / 2
    from scipy.stats import binom

    tail = (1 - CONFIDENCE) / 2
    assert binom.sf(6, 10, summary.recovery_low) == pytest.approx(tail, rel=1e-6)
    assert binom.cdf(7, 10, summary.recovery_high) == pytest.approx(tail, rel=1e-6)


def test_all_recovered_has_the_closed_form_lower_bound():
    (summary,) = summarise(_table(["hover"] * 200, [1.0] * 200))
    assert summary.recovery_high == 1.0
    assert summary.recovery_low == pytest.approx(((1 - CONFIDENCE) / 2) ** (1 / 200), rel=1e-9)


def test_summaries_are_per_design_in_table_order_and_formatted():
    table = _table(["hover", "never", "hover", "hover"], [2.0, None, 1.0, 3.0], designs=["b", "a", "b", "a"])
    summaries = summarise(table)
    assert [s.design for s in summaries] == ["b", "a"]
    assert [s.recovery for s in summaries] == [1.0, 0.5]
    text = format_summary(summaries)
    assert text.splitlines()[0].split()[:4] == ["design", "flights", "reach", "hover"]
    assert "100.00%" in text and "50.00%" in text and math.isnan(summarise(_table(["never"], [None]))[0].median_time_s)


def test_flights_judged_on_mujoco_count_as_their_outcome_there_and_out_of_the_cross_check():
    """Rows the MuJoCo plant judged (the reference model met its singularity) count by their
    outcome there; the cross-check compares only the rows the reference model judged."""
    outcomes = ["hover", "ground", "never", "hover", "singular", "ground"]
    judged_by = ["mujoco", "mujoco", "mujoco", "reference", "reference", "reference"]
    mujoco = ["hover", None, "never", "hover", "never", "hover"]
    (summary,) = summarise(_table(outcomes, [1.0, None, None, 2.0, None, None], mujoco=mujoco, judged_by=judged_by))
    assert summary.counts == {"hover": 2, "never": 1, "diverged": 0, "ground": 2, "rotor": 0, "singular": 1, "controller": 0}
    assert summary.judged_on_mujoco == 3 and (summary.cross_checked, summary.cross_check_agree) == (3, 1)
    header, row = summary_rows([summary])
    assert header[6:] == ["controller", "diverged", "ground", "rotor", "singular", "never", "judged on MuJoCo", "MuJoCo agrees"]
    assert row[6:] == ["0", "0", "2", "0", "1", "1", "3", "1 of 3"]


def test_worst_flights_are_failures_by_severity_then_the_slowest():
    outcomes = ["hover", "never", "hover", "diverged", "singular", "hover", "never", "ground"]
    times = [5.0, None, 9.0, None, None, 9.0, None, None]
    worst = worst_flights(_table(outcomes, times), count=7)
    assert worst["flight"].to_pylist() == [3, 7, 4, 1, 6, 2, 5]


def test_recovery_map_bins_the_shares():
    # four quadrants of (psi, theta): 4/4, 0/4, 2/4, 1/2 reach hover
    psi = [-1, -1, -1, -1, 1, 1, 1, 1, -1, -1, -1, -1, 1, 1]
    theta = [-1, -1, -1, -1, -1, -1, -1, -1, 1, 1, 1, 1, 1, 1]
    outcomes = ["hover"] * 4 + ["never"] * 4 + ["hover", "hover", "never", "never", "hover", "singular"]
    table = _table(outcomes, [1.0] * 14, start_psi=pa.array(psi, pa.float64()), start_theta=pa.array(theta, pa.float64()))
    share, flights, _, _ = recovery_map(table, "psi", "theta", bins=2)
    np.testing.assert_array_equal(flights, [[4, 4], [4, 2]])
    np.testing.assert_array_equal(share, [[1.0, 0.5], [0.0, 0.5]])


def test_the_maps_colour_classes_tell_95_from_100_percent():
    """The same classes for every design, finer near 100 %: 95 %, 99 % and 100 % fall in three
    different ones, a share just under a class's start in the one below; unflown bins stay NaN."""
    shares = [0.0, 0.49, 0.5, 0.949, 0.95, 0.98, 0.99, 0.999, 1.0, math.nan]
    np.testing.assert_array_equal(share_class(shares), [0, 0, 1, 3, 4, 4, 5, 5, 6, math.nan])
    assert len(SHARE_LABELS) == len(SHARE_CLASSES) and SHARE_LABELS[-1] == "100 %" and SHARE_CLASSES[-1] == 1.0


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """`mjheli campaign` on a small envelope, with figures and a recording of the worst flight."""
    directory = tmp_path_factory.mktemp("cli")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = cli.main(["campaign", "--flights", "12", "--duration", "2", "--design", "all", "--chunk-size", "5",
                         "--cross-check", "0.25", "--out", str(directory / "c.parquet"), "--worst", "1",
                         "--figures", str(directory / "figures"), "--record-worst", str(directory / "worst")])
    return code, out.getvalue(), directory


def test_the_command_writes_the_file_and_prints_the_table(ran):
    code, text, directory = ran
    assert code == 0
    table = pq.read_table(directory / "c.parquet")
    assert table.num_rows == 12 * len(DESIGNS) and table["design"].to_pylist()[: len(DESIGNS)] == list(DESIGNS)
    assert f"12 flights x {len(DESIGNS)} design(s), 2 s each, sobol seed 1" in text
    for summary in summarise(table):
        assert f"{summary.recovery:.2%}" in text
    assert text.count("worst flights,") == len(DESIGNS) and f"{directory / 'worst'}" in text
    assert not partial_directory(directory / "c.parquet").exists()


def test_the_command_writes_figures_and_recordings(ran):
    _, _, directory = ran
    names = sorted(p.name for p in (directory / "figures").iterdir())
    assert names == sorted([*(f"roa_{design}.png" for design in DESIGNS), "time_to_hover.png"])
    assert len(list((directory / "worst").glob("flight-*-*.rrd"))) == len(DESIGNS)


def test_figures_of_an_envelope_without_the_mapped_states_are_histograms_only(tmp_path):
    table = _table(["hover", "never"], [1.0, None], start_r=pa.array([0.1, 0.2]))
    assert [p.name for p in write_figures(table, tmp_path)] == ["time_to_hover.png"]


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--range", "speed=0:1"], "unknown start state 'speed'"),
        (["--range", "u=1"], "expected NAME=LOW:HIGH"),
        (["--spread", "m=-2:0"], "must stay positive"),
        (["--design", "derived,lqg"], "expected 'all' or distinct designs"),
        (["--flights", "0"], "must be at least 1"),
        (["--cross-check", "2"], "a share is between 0 and 1"),
        (["--params", "/nonexistent/heli.toml"], "cannot read parameter file"),
    ],
)
def test_bad_arguments_exit_2_with_the_reason(arguments, message, capsys):
    with pytest.raises(SystemExit) as raised:
        cli.main(["campaign", "--flights", "4", *arguments])
    assert raised.value.code == 2
    assert message in capsys.readouterr().err


def test_an_unreachable_scheduler_is_named(tmp_path, capsys):
    code = cli.main(["campaign", "--flights", "2", "--out", str(tmp_path / "x.parquet"), "--scheduler", "tcp://127.0.0.1:9"])
    assert code == 1
    err = capsys.readouterr().err
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in err and "nothing was flown" in err
    assert not (tmp_path / "x.parquet").exists() and not partial_directory(tmp_path / "x.parquet").exists()


def test_the_command_flies_a_campaign_in_real_conditions(tmp_path):
    """--condition, --turbulence, --sensors and --servos reach the campaign: the file has the
    condition columns, in their ranges, and each flight's seeds."""
    out = tmp_path / "gusty.parquet"
    with contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(["campaign", "--flights", "3", "--duration", "2", "--cross-check", "0", "--worst", "0",
                         "--condition", "wind_speed=1:4", "--condition", "wind_direction=0:pi/2", "--turbulence", "light",
                         "--sensors", "rtk", "--servos", "--out", str(out)])
    assert code == 0
    table = pq.read_table(out)
    speeds, directions = table["condition_wind_speed"].to_numpy(), table["condition_wind_direction"].to_numpy()
    assert ((speeds >= 1.0) & (speeds <= 4.0)).all() and ((directions >= 0.0) & (directions <= math.pi / 2)).all()
    assert len(set(table["turbulence_seed"].to_pylist())) == 3
