"""The R-50 identified from flight data (models/r50-flight-id): its conversion to SI, its
assembly against the modes its authors give, and the report model beside it (the numbers of the
flight-validation issue's table)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from mjheli.control.identified import FOOT, INPUTS, STATES, compare, identified_model, load_parameters, quasi_static
from mjheli.control.linear import linearise
from mjheli.errors import ParameterError
from mjheli.physics.params import MODEL_DIR, R50, load_params
from mjheli.physics.state import INPUT_NAMES

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "flight_id.py"


def test_the_file_is_converted_to_si():
    k = load_parameters()
    assert len(k) == 40
    assert k["Xu"] == -0.05046 and k["Tf"] == 0.04631 and k["Lb"] == 166.1  # 1/s, s, 1/s^2: unchanged
    assert k["Xa"] == pytest.approx(-32.2 * FOOT) and k["Xa"] == pytest.approx(-9.81, abs=0.01)  # -g
    assert k["Zcol"] == pytest.approx(-45.84 * FOOT)
    assert k["Lu"] == pytest.approx(-0.1437 / FOOT) and k["Nv"] == pytest.approx(0.30313 / FOOT)


def test_a_file_with_an_unknown_unit_is_refused(tmp_path):
    path = tmp_path / "model.csv"
    path.write_text("name,value,unit\nXu,-0.05,1/fortnight\n")
    with pytest.raises(ParameterError, match="Xu has unit '1/fortnight'"):
        load_parameters(path)


def test_the_assembled_model_has_the_lightly_damped_rotor_fuselage_modes():
    """Mettler et al.'s coupled roll and pitch rotor-fuselage modes: lightly damped, at about
    11.6 and 8.2 rad/s (the issue's figures)."""
    model = identified_model()
    assert model.A.shape == (13, 13) and model.B.shape == (13, 4)
    poles = np.linalg.eigvals(model.A)
    lightly_damped = [z for z in poles if z.imag > 0 and 0 < -z.real / abs(z) < 0.3]  # stable and oscillating
    assert sorted(round(z.imag, 1) for z in lightly_damped) == [8.2, 11.6]
    assert all(-z.real / abs(z) > 0.15 for z in lightly_damped)


def test_the_equations_are_those_of_the_readme():
    model, k = identified_model(), load_parameters()
    A, B = model.A, model.B
    i, j = STATES.index, INPUTS.index
    assert A[i("u"), i("theta")] == k["Xa"] and A[i("v"), i("phi")] == -k["Xa"]  # -g and g
    assert A[i("a"), i("q")] == -1.0 and A[i("a"), i("a")] == -1.0 / k["Tf"]
    assert A[i("b"), i("d")] == k["Bd"] / k["Tf"] and B[i("b"), j("d_lat")] == k["Blat"] / k["Tf"]
    assert A[i("c"), i("c")] == -1.0 / k["Ts"] and B[i("d"), j("d_lat")] == k["Dlat"] / k["Ts"]
    assert A[i("r_fb"), i("r")] == k["Kr"] and A[i("r"), i("r_fb")] == k["Nrfb"]


def test_quasi_static_elimination_has_the_closed_form():
    # x' = -x + y, y' = 2 x - 4 y: with y' = 0, y = x / 2, so x' = -x / 2
    reduced, names = quasi_static(np.array([[-1.0, 1.0], [2.0, -4.0]]), ("x", "y"), {"y"})
    assert names == ("x",) and reduced[0, 0] == pytest.approx(-0.5, rel=1e-15)


def test_the_report_model_differs_from_the_aircraft_as_the_issue_says():
    """The flight-validation issue's table: identified R-50 against the report's model."""
    rows = {c.name: c for c in compare()}
    assert rows["Tf"].identified == pytest.approx(0.046, abs=5e-4) and rows["Tf"].mjheli is None
    assert rows["Ts"].identified == pytest.approx(0.34, abs=5e-3) and rows["Ts"].mjheli == pytest.approx(0.065, abs=5e-4)
    assert rows["Lb"].identified == pytest.approx(166, abs=0.5) and rows["Lb"].mjheli == pytest.approx(59, abs=0.5)
    assert rows["Ma"].identified == pytest.approx(83, abs=0.5) and rows["Ma"].mjheli == pytest.approx(19, abs=0.5)
    assert rows["Xu"].identified == pytest.approx(-0.050, abs=5e-4) and rows["Xu"].mjheli == pytest.approx(0.014, abs=5e-4)
    assert rows["Mq"].identified < 0 < rows["Mq"].mjheli  # the report's mrflap.m pitch-rate sign
    assert rows["Nr"].identified == pytest.approx(-4.1, abs=0.05) and rows["Nr"].mjheli == 0.0  # ideal anti-torque
    assert rows["Xu"].identified == load_parameters()["Xu"]  # u does not reach the rotor states: Xu is its own quasi-static value


def _script():
    spec = importlib.util.spec_from_file_location("flight_id", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def _first_response(A, B, output: int, column: int) -> float:
    """The first nonzero Markov parameter C A^k B: the sign and size of the first derivative of
    `output` that a step of input `column` moves."""
    column_vector = B[:, column]
    while column_vector[output] == 0.0:
        column_vector = A @ column_vector
    return float(column_vector[output])


def test_the_identified_longitudinal_stick_has_the_opposite_sign_of_u_long():
    """Why bode_pitch.png negates d_lon: a positive d_lon first pitches the identified R-50 nose
    down (Ma Alon / Tf = -179 rad/s^2 per stick), a positive u_long pitches both mjheli models nose
    up; lateral stick and u_lat both roll right. In one sign, the flight model's pitch-rate phase is
    the aircraft's to 12 deg from 1 to 8 rad/s; the report's model lags by 56-108 deg there, a real
    difference (its quasi-static Mq is +0.31 1/s, no pitch damping, where the aircraft's is -20.5)."""
    identified, k = identified_model(), load_parameters()
    pitch = _first_response(identified.A, identified.B, STATES.index("q"), INPUTS.index("d_lon"))
    assert pitch == pytest.approx(k["Ma"] * k["Alon"] / k["Tf"], rel=1e-12) and pitch == pytest.approx(-179.0, abs=0.05)
    assert _first_response(identified.A, identified.B, STATES.index("p"), INPUTS.index("d_lat")) == pytest.approx(501.4, abs=0.05)
    flight = load_params(MODEL_DIR / "r50-flight.toml")
    for params in (R50, flight):
        model = linearise(params)
        assert _first_response(model.A, model.B, model.index("q"), INPUT_NAMES.index("u_long")) > 0.0, params.label
        assert _first_response(model.A, model.B, model.index("p"), INPUT_NAMES.index("u_lat")) > 0.0, params.label
    script = _script()
    assert script.STICK_SIGN == {"d_lat": 1.0, "d_lon": -1.0}
    band = np.logspace(0.0, np.log10(8.0), 400)  # 1 to 8 rad/s, where the plot was 180 deg apart
    aircraft = -script.frequency_response(identified.A, identified.B, STATES.index("q"), INPUTS.index("d_lon"), band)

    def lag_deg(params):
        model = linearise(params)
        ours = script.frequency_response(model.A, model.B, model.index("q"), INPUT_NAMES.index("u_long"), band)
        return np.degrees(np.angle(ours / aircraft))

    assert np.max(np.abs(lag_deg(flight))) < 15.0  # 12.0 deg measured, at 6.8 rad/s
    assert np.all(lag_deg(R50) < -50.0)  # -56 to -108 deg measured
    rows = {c.name: c for c in compare(R50)}
    assert rows["Mq"].mjheli == pytest.approx(0.314, abs=5e-4) and rows["Mq"].identified == pytest.approx(-20.55, abs=5e-3)


def test_the_report_model_has_the_lightly_unstable_lateral_oscillation_of_bode_roll():
    """bode_roll.png's 27 dB peak of r50.toml at 0.35 rad/s is the report's linearisation's mode
    0.0067 +- 0.346j (zeta -0.019, a period of 18 s whose amplitude doubles in about 100 s): a swing of v with roll
    leading it by a quarter period, 0.035 rad per m/s. A second-order mode peaks at about
    1 / (2 |zeta|) = 28 dB over its low-frequency gain."""
    model = linearise(R50)
    values, vectors = np.linalg.eig(model.A)
    k = int(np.argmin([abs(z - 0.346j) for z in values]))
    mode, shape = values[k], vectors[:, k]
    assert mode.real == pytest.approx(0.0067, abs=5e-5) and mode.imag == pytest.approx(0.3462, abs=5e-5)
    assert -mode.real / abs(mode) == pytest.approx(-0.0192, abs=5e-4)
    moved = {name: abs(shape[model.index(name)]) for name in ("u", "v", "w", "phi", "theta", "p", "q", "r")}
    assert max(moved, key=moved.get) == "v" and moved["u"] / moved["v"] == pytest.approx(0.19, abs=0.01)
    roll_per_v = shape[model.index("phi")] / shape[model.index("v")]
    assert abs(roll_per_v) == pytest.approx(0.0353, abs=5e-4) and np.degrees(np.angle(roll_per_v)) == pytest.approx(89.0, abs=1.0)
    script = _script()
    frequencies = np.linspace(0.30, 0.40, 2001)
    response = np.abs(script.frequency_response(model.A, model.B, model.index("p"), INPUT_NAMES.index("u_lat"), frequencies))
    at_one = abs(script.frequency_response(model.A, model.B, model.index("p"), INPUT_NAMES.index("u_lat"), [1.0])[0])
    assert frequencies[np.argmax(response)] == pytest.approx(0.347, abs=0.002)
    assert 20 * np.log10(response.max() / at_one) == pytest.approx(27.0, abs=0.5)


def test_the_script_prints_both_models_and_draws_the_bode_plots(tmp_path, capsys):
    script = _script()
    script.main(["--figures", str(tmp_path)])
    out = capsys.readouterr().out
    assert "the R-50 identified from flight data (models/r50-flight-id)" in out
    for name in ("Tf", "Ts", "Lb", "Ma", "Xu", "Yv", "Zw", "Lp", "Mq", "Nr", "wn_roll", "zeta_roll", "wn_pitch", "zeta_pitch"):
        assert any(line.startswith(f"{name} ") for line in out.splitlines()), name
    assert "-2.662 +- 11.578j" in out
    assert "eigenvalues, r50-flight.toml:" in out and "eigenvalues, r50.toml:" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bode_pitch.png", "bode_roll.png"]
    # a first-order lag with a pole at -a: |H(j a)| / |H(0)| = 1 / sqrt(2)
    response = script.frequency_response(np.array([[-2.0]]), np.array([[2.0]]), 0, 0, [0.0, 2.0])
    assert abs(response[1]) / abs(response[0]) == pytest.approx(2**-0.5, rel=1e-12)
