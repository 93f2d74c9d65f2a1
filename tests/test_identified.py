"""The R-50 identified from flight data (models/r50-flight-id): its conversion to SI, its
assembly against the modes its authors give, and the report model beside it (the numbers of the
flight-validation issue's table)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from mjheli.control.identified import FOOT, INPUTS, STATES, compare, identified_model, load_parameters, quasi_static
from mjheli.errors import ParameterError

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


def test_the_script_prints_both_models_and_draws_the_bode_plots(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("flight_id", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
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
