"""The campaign envelope: its defaults, its samplers' properties, its files and its refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import qmc

from mjheli import R50, trim
from mjheli.campaigns.envelope import DEFAULT_START_RANGES, Envelope, flight_params, load_envelope, parse_number
from mjheli.errors import InputError
from mjheli.physics.state import STATE_NAMES


def test_default_envelope_is_the_one_table_11_5_spans():
    assert {
        "u": (-14.0, 14.0), "v": (-8.0, 8.0), "w": (-10.0, 30.0), "phi": (-1.2, 1.2), "theta": (-1.2, 1.2),
        "psi": (-math.pi, math.pi), "p": (-1.0, 1.0), "q": (-1.0, 1.0), "r": (-1.0, 1.0),
    } == DEFAULT_START_RANGES
    assert [d[1] for d in Envelope().dimensions] == ["u", "v", "w", "phi", "theta", "psi", "p", "q", "r"]


@pytest.mark.parametrize("sampler", ["sobol", "lhs", "random"])
def test_samples_lie_in_the_ranges_and_repeat_with_the_seed(sampler):
    envelope = Envelope()
    values = envelope.sample(500, seed=3, sampler=sampler)
    low = np.array([d[2] for d in envelope.dimensions])
    high = np.array([d[3] for d in envelope.dimensions])
    assert values.shape == (500, 9)
    assert np.all(values >= low) and np.all(values <= high)
    np.testing.assert_array_equal(values, envelope.sample(500, seed=3, sampler=sampler))
    assert not np.array_equal(values, envelope.sample(500, seed=4, sampler=sampler))


@pytest.mark.parametrize("sampler", ["sobol", "lhs"])
def test_space_filling_samplers_put_one_point_in_each_stratum(sampler):
    # Latin hypercube by construction, a scrambled Sobol sequence of 2^m points as a (0, m, d)-net:
    # every dimension has exactly one point in each of the n equal intervals of its range.
    n = 256
    values = Envelope(start={"u": (0.0, 1.0), "psi": (-math.pi, math.pi)}).sample(n, seed=1, sampler=sampler)
    for column, (low, high) in zip(values.T, [(0.0, 1.0), (-math.pi, math.pi)]):
        strata = np.floor((column - low) / (high - low) * n).astype(int)
        assert sorted(strata) == list(range(n))


def test_sobol_of_any_count_is_the_start_of_the_balanced_power_of_two_sequence():
    envelope = Envelope(start={"u": (0.0, 1.0), "v": (0.0, 1.0)})
    np.testing.assert_array_equal(envelope.sample(1000, seed=7), qmc.Sobol(2, seed=7).random_base2(10)[:1000])


def test_starts_are_trim_plus_offsets_and_fixed_ranges_are_constants():
    envelope = Envelope(start={"u": (-2.0, 2.0), "z": (-5.0, -5.0)})
    assert [d[1] for d in envelope.dimensions] == ["u"]
    values = envelope.sample(8, seed=0)
    starts = envelope.starts(values, trim(R50).state)
    expected = np.tile(trim(R50).state, (8, 1))
    expected[:, STATE_NAMES.index("u")] += values[:, 0]
    expected[:, STATE_NAMES.index("z")] -= 5.0
    np.testing.assert_array_equal(starts, expected)


def test_parameter_spreads_scale_the_nominal_fields():
    envelope = Envelope(start={}, parameters={"m": (-0.1, 0.1), "I_zz": (0.2, 0.2)})
    values = envelope.sample(16, seed=2)
    factors = envelope.factors(values)
    assert set(factors) == {"m", "I_zz"}
    for i in range(16):
        flown = flight_params(R50, factors, i)
        assert flown.m == R50.m * (1.0 + values[i, 0])
        assert flown.I_zz == R50.I_zz * 1.2
        assert 0.9 * R50.m <= flown.m <= 1.1 * R50.m


def test_a_spread_the_model_refuses_names_the_flight():
    envelope = Envelope(start={}, parameters={"I_zz": (5.0, 5.0)})  # breaks the triangle inequality of inertia
    with pytest.raises(InputError, match=r"flight 0 \(I_zz x 6\).*triangle inequality.*narrow the spreads"):
        flight_params(R50, envelope.factors(envelope.sample(1, seed=0)), 0)


@pytest.mark.parametrize(
    ("start", "parameters", "message"),
    [
        ({"speed": (0, 1)}, {}, "unknown start state 'speed'"),
        ({"u": (2, 1)}, {}, r"start range of u = \[2, 1\]: low must not exceed high"),
        ({"u": (0, "pi/0")}, {}, "cannot read 'pi/0'"),
        ({"u": (0, math.inf)}, {}, "finite number"),
        ({"u": [1]}, {}, r"must be \[low, high\]"),
        ({}, {"mass": (0, 1)}, "unknown parameter 'mass'"),
        ({}, {"u_col_max": (0, 0.1)}, "nominal file's actuator limits"),
        ({}, {"m": (-1.0, 0.1)}, "must stay positive"),
    ],
)
def test_bad_envelopes_are_refused_with_the_entry(start, parameters, message):
    with pytest.raises(InputError, match=message):
        Envelope(start=start, parameters=parameters)


def test_envelope_file_takes_numbers_and_pi(tmp_path):
    path = tmp_path / "envelope.toml"
    path.write_text('[start]\nu = [-3, 3]\npsi = ["-pi/2", "pi/2"]\n[parameters]\nm = [-0.05, 0.05]\n')
    envelope = load_envelope(path)
    assert envelope.start == {"u": (-3.0, 3.0), "psi": (-math.pi / 2, math.pi / 2)}
    assert envelope.parameters == {"m": (-0.05, 0.05)}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[start\n", "cannot read the envelope file"),
        ("[limits]\nu = [0, 1]\n", "unknown table"),
        ("start = 3\n", r"\[start\] must be a table"),
        ('[start]\nu = ["fast", 1]\n', "cannot read 'fast'"),
    ],
)
def test_bad_envelope_files_name_the_file(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as raised:
        load_envelope(path)
    assert str(path) in str(raised.value)


def test_numbers_are_arithmetic_on_literals_and_pi_only():
    assert parse_number("-pi/4") == -math.pi / 4
    assert parse_number("2*3 - 1") == 5.0
    for text in ("__import__('os')", "True", "1e400", "pi/0", "x"):
        with pytest.raises(ValueError, match=r"cannot read|not a finite"):
            parse_number(text)


def test_a_spread_of_a_field_that_is_zero_is_refused(tmp_path, capsys):
    """y_m is 0 on the report's R-50: nominal x (1 + x) would fly the nominal in every flight."""
    with pytest.raises(InputError, match=r"cannot spread y_m: .* has them at 0"):
        flight_params(R50, {"y_m": np.array([1.1])}, 0)
    from mjheli import cli

    out = tmp_path / "r.parquet"
    with pytest.raises(SystemExit) as exited:
        cli.main(["campaign", "--flights", "2", "--spread", "y_m=-0.1:0.1", "--out", str(out)])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "cannot spread y_m" in err, err
    assert list(tmp_path.iterdir()) == []
