"""The helicopter's parameters: one frozen, validated object read from a TOML file.

`models/r50.toml` holds the Yamaha R-50 of the report (docs/model.md section 2). Each entry
is ``name = [value, "unit"]`` inside a section; the loader checks the unit against
`UNITS`, so a file written in other units is rejected instead of silently misread. Every
number the physics, the controller and the MJCF use comes from here or is derived here.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import ParameterError

# Every field of `Params` with the unit its file entry must state.
UNITS: dict[str, str] = {
    "R": "m",
    "R_t": "m",
    "l_m": "m",
    "y_m": "m",
    "h_m": "m",
    "l_t": "m",
    "h_t": "m",
    "i_s": "rad",
    "m": "kg",
    "I_xx": "kg m^2",
    "I_yy": "kg m^2",
    "I_zz": "kg m^2",
    "Omega": "rad/s",
    "a": "1/rad",
    "B": "1",
    "c": "m",
    "I_b": "kg m^2",
    "K_MR": "1",
    "flap_rate_gain": "1",
    "A_Q": "N m / N^1.5",
    "B_Q": "N m",
    "R_CR": "m",
    "R_CR_P": "m",
    "K_CR": "1",
    "rho": "kg/m^3",
    "g": "m/s^2",
    "u_lat_min": "rad",
    "u_lat_max": "rad",
    "u_long_min": "rad",
    "u_long_max": "rad",
    "u_col_min": "rad",
    "u_col_max": "rad",
    "u_ped_min": "N",
    "u_ped_max": "N",
}

_POSITIVE = ("m", "I_xx", "I_yy", "I_zz", "R", "R_t", "R_CR", "R_CR_P", "c", "I_b", "Omega", "rho", "g", "a", "B", "K_MR", "K_CR")
_NON_NEGATIVE = ("A_Q", "B_Q", "flap_rate_gain")
# Actuator ranges (Table 9.1): (lower, upper) field names per input, in the order of
# mjheli.state.INPUT_NAMES.
LIMIT_FIELDS = (("u_lat_min", "u_lat_max"), ("u_long_min", "u_long_max"), ("u_col_min", "u_col_max"), ("u_ped_min", "u_ped_max"))


@dataclasses.dataclass(frozen=True)
class Params:
    """Helicopter parameters in SI units (docs/model.md section 2); derived values are properties."""

    R: float  # m, main-rotor radius
    R_t: float  # m, tail-rotor radius
    l_m: float  # m, main-rotor hub ahead of the COG
    y_m: float  # m, main-rotor hub right of the COG
    h_m: float  # m, main-rotor hub above the COG
    l_t: float  # m, tail-rotor hub behind the COG
    h_t: float  # m, tail-rotor hub above the COG
    i_s: float  # rad, shaft tilt
    m: float  # kg
    I_xx: float  # kg m^2
    I_yy: float  # kg m^2
    I_zz: float  # kg m^2
    Omega: float  # rad/s, main-rotor speed
    a: float  # 1/rad, lift-curve slope
    B: float  # blades
    c: float  # m, blade chord
    I_b: float  # kg m^2, blade flap inertia
    K_MR: float  # swash-plate linkage gain
    flap_rate_gain: float  # on-axis body-rate term of the flapping, in units of 1/Omega (mrflap.m)
    A_Q: float  # N m / N^1.5, drag coefficient
    B_Q: float  # N m, drag offset
    R_CR: float  # m, control-rotor tip radius
    R_CR_P: float  # m, control-rotor paddle inner radius
    K_CR: float  # control-rotor linkage gain
    rho: float  # kg/m^3
    g: float  # m/s^2
    u_lat_min: float  # rad, actuator ranges of Table 9.1
    u_lat_max: float  # rad
    u_long_min: float  # rad
    u_long_max: float  # rad
    u_col_min: float  # rad
    u_col_max: float  # rad
    u_ped_min: float  # N
    u_ped_max: float  # N
    source: str = dataclasses.field(default="", compare=False)  # the file read, and what was changed since

    def __post_init__(self) -> None:
        for name in UNITS:
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ParameterError(f"field '{name}' must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"field '{name}' must be finite, got {float(value)}")
            object.__setattr__(self, name, float(value))
        for name in _POSITIVE:
            if getattr(self, name) <= 0.0:
                raise ParameterError(f"field '{name}' must be positive, got {getattr(self, name)}")
        for name in _NON_NEGATIVE:
            if getattr(self, name) < 0.0:
                raise ParameterError(f"field '{name}' must not be negative, got {getattr(self, name)}")
        if not self.B.is_integer():
            raise ParameterError(f"field 'B' is a number of blades, a whole number, got {self.B}")
        inertia = {"I_xx": self.I_xx, "I_yy": self.I_yy, "I_zz": self.I_zz}
        for name, value in inertia.items():
            others = sum(inertia.values()) - value
            if value > others:
                raise ParameterError(
                    f"field '{name}' = {value} violates the triangle inequality of principal inertia "
                    f"(it exceeds the sum of the other two, {others})"
                )
        if self.R_CR_P >= self.R_CR:
            raise ParameterError(
                f"field 'R_CR_P' = {self.R_CR_P} must be below 'R_CR' = {self.R_CR}: the paddles lie inside the flybar"
            )
        if self.l_t <= 0.0:
            raise ParameterError(f"field 'l_t' must be positive (tail rotor behind the COG), got {self.l_t}")
        for lower, upper in LIMIT_FIELDS:
            if not getattr(self, lower) < getattr(self, upper):
                raise ParameterError(
                    f"field '{lower}' = {getattr(self, lower)} must be below '{upper}' = {getattr(self, upper)}"
                )

    # Derived values are cached: the rotor model reads them several times every stage.
    @functools.cached_property
    def A(self) -> float:
        """Main-rotor disc area [m^2]."""
        return math.pi * self.R**2

    @functools.cached_property
    def gamma(self) -> float:
        """Main-rotor Lock number rho a c R^4 / I_b."""
        return self.rho * self.a * self.c * self.R**4 / self.I_b

    @functools.cached_property
    def xi(self) -> float:
        """Control-rotor paddle factor -1 + (R_CR_P / R_CR)^4."""
        return -1.0 + (self.R_CR_P / self.R_CR) ** 4

    @functools.cached_property
    def gamma_e(self) -> float:
        """Control-rotor Lock number: only the paddles lift, gamma (1 - (R_CR_P/R_CR)^4) (docs/model.md 10)."""
        return -self.gamma * self.xi

    @functools.cached_property
    def thrust_constant(self) -> float:
        """Blade-element thrust per unit of (w_b - v_i), rho Omega R^2 a B c / 4 [N s/m] (6.1)."""
        return self.rho * self.Omega * self.R**2 * self.a * self.B * self.c / 4.0

    @functools.cached_property
    def input_limits(self) -> np.ndarray:
        """(4, 2) lower and upper bound of u_lat, u_long, u_col, u_ped (Table 9.1); read-only."""
        limits = np.array([[getattr(self, lower), getattr(self, upper)] for lower, upper in LIMIT_FIELDS])
        limits.flags.writeable = False
        return limits

    @functools.cached_property
    def vector(self) -> np.ndarray:
        """The fields and derived values as one read-only float64 array, laid out by
        `PARAM_INDEX`: what the compiled kernels take, so another file needs no recompilation."""
        values = [getattr(self, name) for name in VECTOR_FIELDS[: -len(_RECIPROCALS)]]
        # reciprocals, so that the kernels multiply where they would divide on every stage
        values += [1.0 / self.Omega, 1.0 / (self.Omega * self.R), 1.0 / (2.0 * self.rho * self.A), 1.0 / self.l_t,
                   1.0 / self.m, 1.0 / self.I_xx, 1.0 / self.I_yy, 1.0 / self.I_zz]
        vector = np.array(values, dtype=np.float64)
        vector.flags.writeable = False
        return vector

    def replace(self, **changes: float) -> Params:
        """A copy with some fields changed, validated like any other parameter set; its `source`
        says which fields no longer come from the file."""
        source = f"{self.source}, {', '.join(changes)} changed" if self.source and changes else self.source
        return dataclasses.replace(self, **changes, source=source)

    @property
    def label(self) -> str:
        """What this helicopter is, for summaries and recordings: its file (and changes), or that
        it was set in Python."""
        return self.source or "parameters set in Python"

    def fields(self) -> dict[str, float]:
        """The parameter-file fields and their values (what the physics depends on)."""
        return {name: getattr(self, name) for name in UNITS}


# The layout of `Params.vector`: the file's fields, then the derived values the kernels use.
_RECIPROCALS = ("inv_Omega", "inv_tip_speed", "inv_two_rho_A", "inv_l_t", "inv_m", "inv_I_xx", "inv_I_yy", "inv_I_zz")
VECTOR_FIELDS = (*UNITS, "A", "gamma_e", "thrust_constant", *_RECIPROCALS)
PARAM_INDEX = {name: index for index, name in enumerate(VECTOR_FIELDS)}


def load_params(path: str | Path) -> Params:
    """Read and validate a parameter file; errors name the file and the field."""
    path = Path(path)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as error:
        raise ParameterError(f"{path}: cannot read parameter file: {error}") from error
    try:
        return Params(**_entries(document), source=str(path))
    except ParameterError as error:
        raise ParameterError(f"{path}: {error}") from None


def _entries(document: dict) -> dict[str, float]:
    """Flatten ``[section] name = [value, "unit"]`` into {name: value}, checking keys and units."""
    values: dict[str, float] = {}
    for section, table in document.items():
        if not isinstance(table, dict):
            raise ParameterError(f"top-level key '{section}' must be a section of [value, \"unit\"] entries")
        for name, entry in table.items():
            if name not in UNITS:
                raise ParameterError(f"unknown field '{name}' in section [{section}]")
            if name in values:
                raise ParameterError(f"field '{name}' is given twice")
            if not (isinstance(entry, list) and len(entry) == 2 and isinstance(entry[1], str)):
                raise ParameterError(f"field '{name}' must be [value, \"unit\"], got {entry!r}")
            value, unit = entry
            if unit != UNITS[name]:
                raise ParameterError(f"field '{name}' must be given in '{UNITS[name]}', not '{unit}'")
            values[name] = value
    missing = [name for name in UNITS if name not in values]
    if missing:
        raise ParameterError(f"missing field(s): {', '.join(missing)}")
    return values


# models/ ships inside the package (mjheli/models links to it in a source checkout)
MODEL_DIR = Path(str(resources.files("mjheli"))) / "models"
R50: Params = load_params(MODEL_DIR / "r50.toml")
