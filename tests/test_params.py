"""The parameter object and its file loader (docs/model.md section 2)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import mjheli
from mjheli.physics.params import MODEL_DIR, OPTIONAL_FIELDS, OPTIONS, R50, REPORT_FIELDS, UNITS, Params, load_params

# docs/model.md section 2, computed from the table's own expressions (not from models/r50.toml):
# parameters.m, mrflap.m's rate coefficient and Table 9.1.
EXPECTED = {
    "R": 5.05 * 0.3048,
    "R_t": 0.26,
    "l_m": 0.0,
    "y_m": 0.0,
    "h_m": 0.2,
    "l_t": 1.2,
    "h_t": 0.0,
    "I_xx": 0.1997 * 7.345,
    "I_yy": 0.6231 * 7.345,
    "I_zz": 0.6 * 7.345,
    "m": 97.85 / 2.20462262,
    "Omega": 870 / 60 * 2 * math.pi,
    "rho": 1.29,
    "a": 6.0,
    "B": 2.0,
    "c": 0.354 * 0.3048,
    "i_s": 0.0,
    "I_b": 0.86754,
    "R_CR": 0.5,
    "R_CR_P": 0.42,
    "K_MR": 0.2,
    "K_CR": 0.8,
    "A_Q": 0.000018 * 20,
    "B_Q": 0.01,
    "g": 9.81,
    "flap_rate_gain": 700378.9235 * 0.3064032692e-6 * 29,  # mrflap.m, Omega = 29 pi rad/s
    "u_lat_min": -0.175,
    "u_lat_max": 0.175,
    "u_long_min": -0.175,
    "u_long_max": 0.175,
    "u_col_min": 0.0,
    "u_col_max": 0.175,
    "u_ped_min": -52.0,
    "u_ped_max": 52.0,
}

# The rounded numbers docs/model.md section 2 prints: |value - printed| <= half a unit in the last digit.
PRINTED = {
    "R": (1.53924, 5e-6),
    "I_xx": (1.46680, 5e-6),
    "I_yy": (4.57667, 5e-6),
    "I_zz": (4.40700, 5e-6),
    "m": (44.3840, 5e-5),
    "Omega": (91.1062, 5e-5),
    "c": (0.107899, 5e-7),
    "A_Q": (3.6e-4, 1e-15),
}


def test_every_field_has_a_unit_and_no_more():
    """The report's fields are those of docs/model.md section 2 (flap_rate_gain, for its algebraic
    flapping, and A_Q, B_Q, for its torque, among them); besides them a Params holds the options of
    section 15, their optional fields, and where it came from."""
    assert {*REPORT_FIELDS, "flap_rate_gain", "A_Q", "B_Q"} == set(EXPECTED)
    assert set(UNITS) == set(EXPECTED) | set(OPTIONAL_FIELDS)
    assert {f.name for f in mjheli.Params.__dataclass_fields__.values()} == {*UNITS, *OPTIONS, "source"}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_r50_field_matches_model_md_section_2(name):
    """Each R-50 number equals docs/model.md section 2's expression (relative 1e-12)."""
    assert getattr(mjheli.R50, name) == pytest.approx(EXPECTED[name], rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("name", sorted(PRINTED))
def test_r50_field_matches_printed_rounded_value(name):
    """The values docs/model.md section 2 prints, within their rounding."""
    value, half_unit = PRINTED[name]
    assert abs(getattr(mjheli.R50, name) - value) <= half_unit


def test_r50_derived_disc_area():
    """docs/model.md section 2: A = pi R^2 = 7.4432 m^2."""
    assert pytest.approx(math.pi * EXPECTED["R"] ** 2, rel=1e-12) == mjheli.R50.A
    assert abs(mjheli.R50.A - 7.4432) <= 5e-5


def test_r50_derived_lock_number():
    """docs/model.md section 2: gamma = rho a c R^4 / I_b = 5.40375."""
    assert abs(mjheli.R50.gamma - 5.40375) <= 5e-6


def test_r50_derived_paddle_factor():
    """docs/model.md section 2: xi = -1 + (R_CR_P / R_CR)^4 = -0.502129."""
    assert abs(mjheli.R50.xi - (-0.502129)) <= 5e-7


def test_r50_derived_control_rotor_lock_number():
    """MODEL.md section 10: gamma_e = gamma (1 - (R_CR_P/R_CR)^4) = -gamma xi = 2.71338."""
    assert abs(mjheli.R50.gamma_e - 2.71338) <= 5e-6
    assert mjheli.R50.gamma_e == pytest.approx(-mjheli.R50.gamma * mjheli.R50.xi, rel=1e-14)


def test_r50_is_frozen():
    """DESIGN.md: one frozen parameter object."""
    with pytest.raises(AttributeError):
        mjheli.R50.m = 1.0  # type: ignore[misc]


# ---------------------------------------------------------------- the file loader


def _entries(params: mjheli.Params) -> dict[str, list]:
    """The fields models/r50.toml has (the report's), as [value, unit]."""
    return {name: [getattr(params, name), UNITS[name]] for name in UNITS if name in EXPECTED}


def _toml_value(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)  # shortest round-tripping decimal
    return str(value)


def write_params(path: Path, entries: dict[str, list], section: str = "all") -> Path:
    """Write ``[section] name = [value, "unit"]`` entries as a parameter file."""
    lines = [f"[{section}]"]
    for name, (value, unit) in entries.items():
        lines.append(f"{name} = [{_toml_value(value)}, {_toml_value(unit)}]")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def rejected(path: Path) -> str:
    """The ParameterError message for a file that must be rejected; it names the file."""
    with pytest.raises(mjheli.ParameterError) as info:
        mjheli.load_params(path)
    message = str(info.value)
    assert str(path) in message, f"error does not name the file: {message}"
    return message


def test_round_trip_of_r50_through_a_file(tmp_path):
    """Writing R50 back out and loading it gives an equal object."""
    path = write_params(tmp_path / "r50_copy.toml", _entries(mjheli.R50))
    assert mjheli.load_params(path) == mjheli.R50


def test_round_trip_keeps_sections(tmp_path):
    """Entries may be spread over several sections (as models/r50.toml is)."""
    entries = _entries(mjheli.R50)
    names = list(entries)
    text = "[first]\n" + "".join(f'{n} = [{entries[n][0]!r}, "{entries[n][1]}"]\n' for n in names[:10])
    text += "[second]\n" + "".join(f'{n} = [{entries[n][0]!r}, "{entries[n][1]}"]\n' for n in names[10:])
    path = tmp_path / "sections.toml"
    path.write_text(text, encoding="utf-8")
    assert mjheli.load_params(path) == mjheli.R50


def test_load_params_accepts_str_path(tmp_path):
    """load_params takes a str as well as a Path."""
    path = write_params(tmp_path / "r50_copy.toml", _entries(mjheli.R50))
    assert mjheli.load_params(str(path)) == mjheli.R50


@pytest.mark.parametrize("name", ["m", "I_zz", "R_CR_P", "g"])
def test_rejects_missing_key(tmp_path, name):
    """A file without one of the fields is rejected, naming file and field."""
    entries = _entries(mjheli.R50)
    del entries[name]
    message = rejected(write_params(tmp_path / "missing.toml", entries))
    assert name in message and "missing" in message


def test_rejects_unknown_key(tmp_path):
    """An unknown field (a typo) is rejected, naming file and field."""
    entries = _entries(mjheli.R50)
    entries["Omgea"] = [91.1, "rad/s"]
    message = rejected(write_params(tmp_path / "unknown.toml", entries))
    assert "Omgea" in message and "unknown" in message


@pytest.mark.parametrize("bad", ["heavy", True, [1.0]], ids=["string", "bool", "list"])
def test_rejects_non_numeric_value(tmp_path, bad):
    """A value that is not a number is rejected, naming file and field."""
    entries = _entries(mjheli.R50)
    entries["m"] = [bad, "kg"]
    if isinstance(bad, list):  # write the nested list by hand
        path = write_params(tmp_path / "nonnumeric.toml", {k: v for k, v in entries.items() if k != "m"})
        path.write_text(path.read_text() + 'm = [[1.0], "kg"]\n', encoding="utf-8")
    else:
        path = write_params(tmp_path / "nonnumeric.toml", entries)
    message = rejected(path)
    assert "'m'" in message


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("name", ["rho", "h_m"])
def test_rejects_non_finite_value(tmp_path, name, bad):
    """nan and +-inf are rejected, naming file and field."""
    entries = _entries(mjheli.R50)
    entries[name][0] = bad
    message = rejected(write_params(tmp_path / "nonfinite.toml", entries))
    assert f"'{name}'" in message and "finite" in message


POSITIVE_FIELDS = ["m", "I_xx", "I_yy", "I_zz", "R", "R_t", "R_CR", "R_CR_P", "c", "I_b", "Omega", "rho"]


@pytest.mark.parametrize("value", [0.0, -1.0], ids=["zero", "negative"])
@pytest.mark.parametrize("name", POSITIVE_FIELDS)
def test_rejects_non_positive_physical_quantity(tmp_path, name, value):
    """Mass, each inertia, each radius, chord, blade inertia, Omega and rho must be > 0."""
    entries = _entries(mjheli.R50)
    entries[name][0] = value
    message = rejected(write_params(tmp_path / "nonpositive.toml", entries))
    assert f"'{name}'" in message and "positive" in message


@pytest.mark.parametrize("name", ["I_xx", "I_yy", "I_zz"])
def test_rejects_inertia_violating_triangle_inequality(tmp_path, name):
    """Principal inertia: each moment must not exceed the sum of the other two."""
    entries = _entries(mjheli.R50)
    entries[name][0] = 1.01 * sum(entries[n][0] for n in ("I_xx", "I_yy", "I_zz") if n != name)
    message = rejected(write_params(tmp_path / "triangle.toml", entries))
    assert f"'{name}'" in message and "triangle" in message


@pytest.mark.parametrize("value", [0.5, 0.6], ids=["equal", "outside"])
def test_rejects_paddle_radius_not_inside_flybar(tmp_path, value):
    """R_CR_P >= R_CR (paddles not inside the flybar, xi >= 0) is rejected."""
    entries = _entries(mjheli.R50)
    entries["R_CR_P"][0] = value
    message = rejected(write_params(tmp_path / "paddle.toml", entries))
    assert "'R_CR_P'" in message and "R_CR" in message


@pytest.mark.parametrize("name,unit", [("m", "lb"), ("R", "ft"), ("Omega", "rpm"), ("I_xx", "slug ft^2")])
def test_rejects_wrong_unit_string(tmp_path, name, unit):
    """A unit other than the table's is rejected (not silently misread), naming file and field."""
    entries = _entries(mjheli.R50)
    entries[name][1] = unit
    message = rejected(write_params(tmp_path / "units.toml", entries))
    assert f"'{name}'" in message and unit in message


def test_rejects_entry_without_unit(tmp_path):
    """A bare number instead of [value, "unit"] is rejected, naming file and field."""
    entries = _entries(mjheli.R50)
    del entries["c"]
    path = write_params(tmp_path / "bare.toml", entries)
    path.write_text(path.read_text() + "c = 0.1078992\n", encoding="utf-8")
    message = rejected(path)
    assert "'c'" in message


def test_rejects_malformed_toml(tmp_path):
    """Malformed TOML is rejected with the file and the decoder's position (line 3: the R entry).

    A syntax error has no field to name; the decoder's line number points at it."""
    path = tmp_path / "malformed.toml"
    path.write_text('[geometry]\nR_t = [0.26, "m"]\nR == [1.53924, "m"]\nh_m = [0.2, "m"]\n', encoding="utf-8")
    message = rejected(path)
    assert "line 3" in message


def test_rejects_missing_file(tmp_path):
    """A file that does not exist is a ParameterError naming it."""
    rejected(tmp_path / "nowhere.toml")


def test_replace_validates():
    """Params.replace runs the same validation as the loader."""
    with pytest.raises(mjheli.ParameterError, match="'m'"):
        mjheli.R50.replace(m=-1.0)
    assert mjheli.R50.replace(m=2.0).m == 2.0


def test_replace_refuses_what_is_not_a_field_or_an_option():
    """A misspelt field is a ParameterError naming it (it was a TypeError); options may be replaced."""
    with pytest.raises(mjheli.ParameterError, match="cannot replace 'mass', 'source': not a parameter-file option or field"):
        R50.replace(mass=50.0, source="elsewhere")
    assert R50.replace(tail_rotor="ideal") == R50


def test_an_integer_entry_is_the_float_it_names(tmp_path):
    """TOML integers (`m = [44, "kg"]`) read as floats; one beyond the float range is refused (see test_bad_arguments)."""
    entries = _entries(mjheli.R50)
    entries["m"], entries["B"] = [44, "kg"], [2, "1"]
    params = load_params(write_params(tmp_path / "integers.toml", entries))
    assert params.m == 44.0 and type(params.m) is float and type(params.B) is float
    assert params.replace(m=R50.m) == R50


def test_the_source_says_where_the_numbers_come_from(tmp_path):
    path = tmp_path / "copy.toml"
    path.write_text((MODEL_DIR / "r50.toml").read_text())
    copy = load_params(path)
    assert copy.source == str(path) and copy.label == str(path)
    assert copy == R50  # the source is not a parameter
    assert copy.replace(m=50.0, I_xx=2.0).source == f"{path}, m, I_xx changed"
    assert copy.replace().source == str(path)
    bare = Params(**copy.fields())
    assert bare.source == "" and bare.label == "parameters set in Python" and bare == R50
