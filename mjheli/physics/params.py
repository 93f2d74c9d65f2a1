"""The helicopter's parameters: one frozen, validated object read from a TOML file.

`models/r50.toml` holds the Yamaha R-50 of the report (docs/model.md section 2). Each entry
is ``name = [value, "unit"]`` inside a section; the loader checks the unit against
`UNITS`, so a file written in other units is rejected instead of silently misread. Every
number the physics, the controller and the MJCF use comes from here or is derived here.

The report's model needs the fields of `REPORT_FIELDS`. The physics it left out (docs/model.md
section 15) are options: the ``[options]`` section chooses the flapping, the tail rotor, the control rotor,
the ground effect, the inflow and the rotor's torque, and the fields of `OPTIONAL_FIELDS` default to the
report's model (zero areas and springs, the flybar's Lock number scaled from the main blade's), so a
file without them flies as the report. A few of them belong to one choice of an option and are refused
with the other: `flap_rate_gain` to the algebraic flapping, `A_Q` and `B_Q` to the report's torque.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import stat
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from mjheli.errors import ParameterError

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
    # --- options of the flight-validated model (docs/model.md section 15); absent: the report's
    "K_beta": "N m/rad",  # hub's restoring moment per rad of tip-path-plane tilt
    "a_CR": "1/rad",  # flybar paddles' lift-curve slope
    "c_CR": "m",  # flybar paddle chord
    "I_CR": "kg m^2",  # flap inertia of one flybar arm about the teeter axis
    "Omega_t": "rad/s",  # tail-rotor speed (blade-element tail rotor)
    "a_t": "1/rad",
    "B_t": "1",
    "c_t": "m",
    "K_gyro": "rad/(rad/s)",  # yaw-rate gyro: tail pitch per yaw rate
    "T_gyro": "s",  # yaw-rate gyro's filter time constant
    "S_fx": "m^2",  # fuselage flat-plate drag areas (Heffley and Mnich)
    "S_fy": "m^2",
    "S_fz": "m^2",
    "S_vf": "m^2",  # vertical fin
    "a_vf": "1/rad",
    "l_vf": "m",
    "h_vf": "m",
    "S_hs": "m^2",  # horizontal stabilizer
    "a_hs": "1/rad",
    "l_hs": "m",
    "h_hs": "m",
    "C_d0": "1",  # main-rotor blades' profile drag coefficient (rotor_torque = "power")
}
# The choices of [options], the default (the report's model) first.
OPTIONS: dict[str, tuple[str, ...]] = {
    "flapping": ("algebraic", "first-order"),  # mrflap.m's algebraic flapping, or section 15.1
    "tail_rotor": ("ideal", "blade-element"),  # the report's ideal anti-torque, or section 15.4
    "control_rotor": ("second-order", "first-order"),  # the flybar of section 10, or Figure 7.4's (section 10.1)
    "ground_effect": ("none", "cheeseman-bennett"),  # free air, or the ground's image rotor (section 18.4)
    "inflow": ("report", "signed"),  # (6.2) as printed, v_i >= 0 at any thrust; or v_i along the thrust (section 18.5)
    "rotor_torque": ("report", "power"),  # (5.24)'s A_Q T^1.5 + B_Q, or the rotor's induced and profile power over Omega (section 20)
}
# Fields that may be left out, and what leaving them out means: None is "not used" (the report's
# flybar Lock number, no tail-rotor blades, no gyro filter, the report's torque or none of its
# coefficients), zero is an absent spring, area or arm.
OPTIONAL_FIELDS: dict[str, float | None] = {
    "flap_rate_gain": None, "A_Q": None, "B_Q": None, "C_d0": None, "K_beta": 0.0, "a_CR": None, "c_CR": None, "I_CR": None,
    "Omega_t": None, "a_t": None, "B_t": None, "c_t": None, "K_gyro": 0.0, "T_gyro": None,
    "S_fx": 0.0, "S_fy": 0.0, "S_fz": 0.0, "S_vf": 0.0, "a_vf": 0.0, "l_vf": 0.0, "h_vf": 0.0,
    "S_hs": 0.0, "a_hs": 0.0, "l_hs": 0.0, "h_hs": 0.0,
}
REPORT_FIELDS = tuple(name for name in UNITS if name not in OPTIONAL_FIELDS)
_FLYBAR_FIELDS = ("a_CR", "c_CR", "I_CR")
_TAIL_ROTOR_FIELDS = ("Omega_t", "a_t", "B_t", "c_t")

_POSITIVE = ("m", "I_xx", "I_yy", "I_zz", "R", "R_t", "R_CR", "R_CR_P", "c", "I_b", "Omega", "rho", "g", "a", "B", "K_MR", "K_CR",
             "a_CR", "c_CR", "I_CR", "Omega_t", "a_t", "B_t", "c_t", "T_gyro")
_NON_NEGATIVE = ("A_Q", "B_Q", "C_d0", "flap_rate_gain", "K_beta", "K_gyro", "S_fx", "S_fy", "S_fz", "S_vf", "a_vf", "S_hs", "a_hs")
# Actuator ranges (Table 9.1): (lower, upper) field names per input, in the order of
# mjheli.physics.state.INPUT_NAMES.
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
    u_ped_min: float  # N (ideal tail rotor) or rad (blade-element tail rotor: the pedal is its pitch)
    u_ped_max: float  # N or rad
    flap_rate_gain: float | None = None  # on-axis body-rate term of the algebraic flapping, in units of 1/Omega (mrflap.m)
    A_Q: float | None = None  # N m / N^1.5, drag coefficient of the report's torque (5.24)
    B_Q: float | None = None  # N m, its drag offset
    flapping: str = "algebraic"  # [options], see OPTIONS
    tail_rotor: str = "ideal"
    control_rotor: str = "second-order"
    ground_effect: str = "none"
    inflow: str = "report"
    rotor_torque: str = "report"
    K_beta: float = 0.0  # N m/rad, hub stiffness as a moment per rad of tip-path-plane tilt
    a_CR: float | None = None  # 1/rad, flybar paddles (all three or none: the report's scaled Lock number)
    c_CR: float | None = None  # m
    I_CR: float | None = None  # kg m^2
    Omega_t: float | None = None  # rad/s, blade-element tail rotor (all four with tail_rotor = "blade-element")
    a_t: float | None = None  # 1/rad
    B_t: float | None = None  # blades
    c_t: float | None = None  # m
    K_gyro: float = 0.0  # rad/(rad/s), yaw-rate gyro gain (0: no gyro)
    T_gyro: float | None = None  # s, its filter time constant
    S_fx: float = 0.0  # m^2, fuselage drag areas along x, y, z
    S_fy: float = 0.0
    S_fz: float = 0.0
    S_vf: float = 0.0  # m^2, vertical fin area, lift slope, arm behind and height above the COG
    a_vf: float = 0.0
    l_vf: float = 0.0
    h_vf: float = 0.0
    S_hs: float = 0.0  # m^2, horizontal stabilizer, likewise
    a_hs: float = 0.0
    l_hs: float = 0.0
    h_hs: float = 0.0
    C_d0: float | None = None  # main-rotor blades' profile drag coefficient (rotor_torque = "power")
    source: str = dataclasses.field(default="", compare=False)  # the file read, and what was changed since

    def __post_init__(self) -> None:
        for option, choices in OPTIONS.items():
            if getattr(self, option) not in choices:
                raise ParameterError(f"option '{option}' must be one of {', '.join(map(repr, choices))}, got {getattr(self, option)!r}")
        for name in UNITS:
            value = getattr(self, name)
            if value is None and name in OPTIONAL_FIELDS and OPTIONAL_FIELDS[name] is None:
                continue
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ParameterError(f"field '{name}' must be a number, got {value!r}")
            value = float_value(name, value)
            if not math.isfinite(value):
                raise ParameterError(f"field '{name}' must be finite, got {value}")
            object.__setattr__(self, name, value)
        for name in _POSITIVE:
            if getattr(self, name) is not None and getattr(self, name) <= 0.0:
                raise ParameterError(f"field '{name}' must be positive, got {getattr(self, name)}")
        for name in _NON_NEGATIVE:
            if getattr(self, name) is not None and getattr(self, name) < 0.0:
                raise ParameterError(f"field '{name}' must not be negative, got {getattr(self, name)}")
        for name in ("B", "B_t"):
            if getattr(self, name) is not None and not getattr(self, name).is_integer():
                raise ParameterError(f"field '{name}' is a number of blades, a whole number, got {getattr(self, name)}")
        self._check_options()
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

    def _check_options(self) -> None:
        """The fields each option needs, and no field that the chosen options would ignore."""
        def given(names) -> list[str]:
            return [name for name in names if getattr(self, name) is not None]

        if self.flapping == "algebraic" and self.flap_rate_gain is None:
            raise ParameterError("field 'flap_rate_gain' is needed by flapping = 'algebraic' (mrflap.m)")
        if self.flapping == "first-order" and self.flap_rate_gain is not None:
            raise ParameterError("field 'flap_rate_gain' belongs to the algebraic flapping: first-order flapping "
                                 "takes its rate terms from the Lock number (docs/model.md 15.1); remove it")
        if len(given(_FLYBAR_FIELDS)) not in (0, len(_FLYBAR_FIELDS)):
            raise ParameterError(f"the flybar's own paddles need all of {', '.join(_FLYBAR_FIELDS)} (or none: the report's "
                                 f"Lock number scaled from the main blade's), got only {', '.join(given(_FLYBAR_FIELDS))}")
        tail = given(_TAIL_ROTOR_FIELDS)
        if self.tail_rotor == "blade-element" and len(tail) != len(_TAIL_ROTOR_FIELDS):
            missing = [name for name in _TAIL_ROTOR_FIELDS if name not in tail]
            raise ParameterError(f"tail_rotor = 'blade-element' needs field(s) {', '.join(missing)}")
        gyro = [name for name in ("K_gyro", "T_gyro") if getattr(self, name)]
        if self.tail_rotor == "ideal" and (tail or gyro):
            raise ParameterError(f"the ideal tail rotor has no blades or gyro: field(s) {', '.join([*tail, *gyro])} "
                                 "need tail_rotor = 'blade-element'")
        if self.K_gyro > 0.0 and self.T_gyro is None:
            raise ParameterError("a yaw-rate gyro (K_gyro > 0) needs its filter time constant 'T_gyro'")
        torque = given(("A_Q", "B_Q", "C_d0"))
        needed = ["C_d0"] if self.rotor_torque == "power" else ["A_Q", "B_Q"]
        if torque != needed:
            missing, extra = [name for name in needed if name not in torque], [name for name in torque if name not in needed]
            raise ParameterError(f"rotor_torque = '{self.rotor_torque}' takes its torque from field(s) {', '.join(needed)} "
                                 f"(docs/model.md 5 and 20): " + "; ".join(
                                     [f"give {', '.join(missing)}"] * bool(missing) + [f"remove {', '.join(extra)}"] * bool(extra)))

    @property
    def first_order_flapping(self) -> bool:
        return self.flapping == "first-order"

    @property
    def first_order_control_rotor(self) -> bool:
        return self.control_rotor == "first-order"

    @property
    def ground_effect_code(self) -> float:
        """1.0 where the main rotor feels the ground (docs/model.md 18.4), else 0.0: the kernels' code of
        the ground-effect option, which acts only where a plant has a ground (`set_ground`)."""
        return float(self.ground_effect == "cheeseman-bennett")

    @property
    def signed_inflow_code(self) -> float:
        """1.0 where the main rotor's induced velocity takes the sign of its thrust (docs/model.md 18.5), else 0.0."""
        return float(self.inflow == "signed")

    @property
    def power_torque_code(self) -> float:
        """1.0 where the main rotor's torque is its power over Omega (docs/model.md 20), else 0.0."""
        return float(self.rotor_torque == "power")

    @property
    def blade_element_tail_rotor(self) -> bool:
        return self.tail_rotor == "blade-element"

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
        """Control-rotor Lock number. The report's: only the paddles lift, on the main blade's section
        and inertia, gamma (1 - (R_CR_P/R_CR)^4) (docs/model.md 10); with the flybar's own paddles
        (a_CR, c_CR, I_CR), rho a_CR c_CR (R_CR^4 - R_CR_P^4) / I_CR (section 15.3)."""
        if self.I_CR is None:
            return -self.gamma * self.xi
        return self.rho * self.a_CR * self.c_CR * (self.R_CR**4 - self.R_CR_P**4) / self.I_CR

    @functools.cached_property
    def flapping_time_constant(self) -> float:
        """First-order tip-path-plane time constant 16 / (gamma Omega) [s] (section 15.1)."""
        return 16.0 / (self.gamma * self.Omega)

    @functools.cached_property
    def hub_spring(self) -> float:
        """The hub stiffness as the blade's non-dimensional flap-frequency excess nu^2 - 1 =
        2 K_beta / (B I_b Omega^2): B blades with springs K_b give a hub moment (B/2) K_b per rad."""
        return 2.0 * self.K_beta / (self.B * self.I_b * self.Omega**2)

    @functools.cached_property
    def tail_thrust_constant(self) -> float:
        """The blade-element tail rotor's thrust per unit of (w_b - v_i) [N s/m], as (6.1)."""
        if not self.blade_element_tail_rotor:
            return 0.0
        return self.rho * self.Omega_t * self.R_t**2 * self.a_t * self.B_t * self.c_t / 4.0

    @functools.cached_property
    def thrust_constant(self) -> float:
        """Blade-element thrust per unit of (w_b - v_i), rho Omega R^2 a B c / 4 [N s/m] (6.1)."""
        return self.rho * self.Omega * self.R**2 * self.a * self.B * self.c / 4.0

    @functools.cached_property
    def profile_power(self) -> float:
        """The main rotor's profile power in hover, (sigma C_d0 / 8) rho A (Omega R)^3 [W] with solidity
        sigma = B c / (pi R) (docs/model.md 20); NaN with the report's torque, which has none."""
        if self.C_d0 is None:
            return math.nan
        solidity = self.B * self.c / (math.pi * self.R)
        return solidity * self.C_d0 / 8.0 * self.rho * self.A * (self.Omega * self.R) ** 3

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
        values = [_number(getattr(self, name)) for name in VECTOR_FIELDS[: -len(_RECIPROCALS)]]
        # reciprocals, so that the kernels multiply where they would divide on every stage
        values += [1.0 / self.Omega, 1.0 / (self.Omega * self.R), 1.0 / (2.0 * self.rho * self.A), 1.0 / self.l_t,
                   1.0 / self.m, 1.0 / self.I_xx, 1.0 / self.I_yy, 1.0 / self.I_zz]
        vector = np.array([*values, *self.option_codes, self.ground_effect_code, self.signed_inflow_code, self.power_torque_code],
                          dtype=np.float64)
        vector.flags.writeable = False
        return vector

    def replace(self, **changes: float | str) -> Params:
        """A copy with some fields changed, validated like any other parameter set; its `source`
        says which fields no longer come from the file."""
        unknown = [name for name in changes if name not in OPTIONS and name not in UNITS]
        if unknown:
            raise ParameterError(f"cannot replace {', '.join(map(repr, unknown))}: not a parameter-file option or field "
                                 f"(a field of UNITS such as 'm' or 'I_xx', or an option: {', '.join(OPTIONS)})")
        source = f"{self.source}, {', '.join(changes)} changed" if self.source and changes else self.source
        return dataclasses.replace(self, **changes, source=source)

    @property
    def label(self) -> str:
        """What this helicopter is, for summaries and recordings: its file (and changes), or that
        it was set in Python."""
        return self.source or "parameters set in Python"

    def fields(self) -> dict[str, float | str | None]:
        """The parameter-file options and fields and their values (what the physics depends on)."""
        return {name: getattr(self, name) for name in (*OPTIONS, *UNITS)}

    @functools.cached_property
    def option_codes(self) -> tuple[float, float, float, float]:
        """The options as numbers for the kernels: first-order flapping, blade-element tail rotor,
        airframe forces, first-order control rotor (each 1.0 or 0.0), so that the report's model runs
        none of their code."""
        airframe = any(getattr(self, name) for name in ("S_fx", "S_fy", "S_fz", "S_vf", "S_hs"))
        return (float(self.first_order_flapping), float(self.blade_element_tail_rotor), float(airframe),
                float(self.first_order_control_rotor))


def _number(value: float | None) -> float:
    return math.nan if value is None else value


# The layout of `Params.vector`: the file's fields, then the derived values the kernels use
# (a field left out is NaN), then the options as numbers.
_RECIPROCALS = ("inv_Omega", "inv_tip_speed", "inv_two_rho_A", "inv_l_t", "inv_m", "inv_I_xx", "inv_I_yy", "inv_I_zz")
_DERIVED = ("A", "gamma_e", "thrust_constant", "flapping_time_constant", "hub_spring", "tail_thrust_constant", "profile_power")
_CODES = ("first_order_flapping_code", "blade_element_tail_rotor_code", "airframe_code", "first_order_control_rotor_code",
          "ground_effect_code", "signed_inflow_code", "power_torque_code")
VECTOR_FIELDS = (*UNITS, *_DERIVED, *_RECIPROCALS)
PARAM_INDEX = {name: index for index, name in enumerate((*VECTOR_FIELDS, *_CODES))}


MAX_FILE_SIZE = 1 << 20  # bytes: a parameter, sensor or envelope file is a page of text


def read_toml(path: Path, what: str) -> dict:
    """The TOML document at `path`, or a ParameterError naming the file and saying what it was for.

    Only a regular file of at most MAX_FILE_SIZE bytes is read: a device such as /dev/zero would
    be read for ever, and a FIFO blocks until something writes to it."""
    try:
        regular = stat.S_ISREG(os.stat(path).st_mode)
        if regular:
            with open(path, "rb") as file:
                data = file.read(MAX_FILE_SIZE + 1)
    except OSError as error:
        raise ParameterError(f"{path}: cannot read {what}: {error}") from error
    if not regular:
        raise ParameterError(f"{path}: cannot read {what}: not a regular file (a directory, a device or a FIFO)")
    if len(data) > MAX_FILE_SIZE:
        raise ParameterError(f"{path}: cannot read {what}: larger than {MAX_FILE_SIZE >> 20} MiB, far more than one holds")
    try:
        return tomllib.loads(data.decode("utf-8"))
    except RecursionError:  # arrays or tables nested thousands deep
        raise ParameterError(f"{path}: cannot read {what}: its arrays or tables are nested too deeply") from None
    except ValueError as error:  # not UTF-8, not TOML, or an integer of more than 4300 digits
        raise ParameterError(f"{path}: cannot read {what}: {error}") from error


def float_value(name: str, value) -> float:
    """A number as a float; an integer beyond the float range (TOML reads any number of digits) is
    a ParameterError naming the field, not an OverflowError."""
    try:
        return float(value)
    except OverflowError:
        raise ParameterError(f"field '{name}' is an integer beyond the range of a float (about 1.8e308)") from None


def entry_value(name: str, entry, unit: str):
    """The value of a ``name = [value, "unit"]`` entry whose unit must be `unit`."""
    if not (isinstance(entry, list) and len(entry) == 2 and isinstance(entry[1], str)):
        raise ParameterError(f"field '{name}' must be [value, \"unit\"], got {entry!r}")
    value, given = entry
    if given != unit:
        raise ParameterError(f"field '{name}' must be given in '{unit}', not '{given}'")
    if isinstance(value, int) and not isinstance(value, bool):
        return float_value(name, value)
    return value


def load_params(path: str | Path) -> Params:
    """Read and validate a parameter file; errors name the file and the field."""
    if not isinstance(path, (str, os.PathLike)):
        raise ParameterError(f"a parameter file is named by a path (str or os.PathLike), got {path!r}")
    path = Path(path)
    document = read_toml(path, "parameter file")
    try:
        return Params(**_entries(document), source=str(path))
    except ParameterError as error:
        raise ParameterError(f"{path}: {error}") from None


def _entries(document: dict) -> dict[str, float | str]:
    """Flatten ``[section] name = [value, "unit"]`` and the ``[options]`` into {name: value},
    checking keys and units (the pedal's limits are in rad when it sets a blade-element tail
    rotor's pitch, else in N)."""
    values: dict[str, float | str] = {}
    options = document.get("options", {})
    if not isinstance(options, dict):
        raise ParameterError("top-level key 'options' must be a section of name = \"choice\" entries")
    for name, choice in options.items():
        if name not in OPTIONS:
            raise ParameterError(f"unknown option '{name}' in section [options]: the options are {', '.join(OPTIONS)}")
        values[name] = choice
    pedal_unit = "rad" if options.get("tail_rotor") == "blade-element" else "N"
    units = UNITS | {"u_ped_min": pedal_unit, "u_ped_max": pedal_unit}
    for section, table in document.items():
        if section in ("options", "sensors"):  # the options are read above; the sensors are mjheli.conditions.sensors'
            continue
        if not isinstance(table, dict):
            raise ParameterError(f"top-level key '{section}' must be a section of [value, \"unit\"] entries")
        for name, entry in table.items():
            if name not in UNITS:
                raise ParameterError(f"unknown field '{name}' in section [{section}]")
            if name in values:
                raise ParameterError(f"field '{name}' is given twice")
            values[name] = entry_value(name, entry, units[name])
    missing = [name for name in REPORT_FIELDS if name not in values]
    if missing:
        raise ParameterError(f"missing field(s): {', '.join(missing)}")
    return values


# models/ ships inside the package (mjheli/models links to it in a source checkout)
MODEL_DIR = Path(str(resources.files("mjheli"))) / "models"
R50: Params = load_params(MODEL_DIR / "r50.toml")
