"""The envelope of a campaign: ranges of start offsets and of parameter spreads, and its samples.

A start is the nominal model's hover trim plus an offset per state, drawn uniformly from
``[low, high]``; a parameter spread draws a factor ``1 + x`` with x in ``[low, high]`` and flies
the nominal value times it. The default is the envelope that Table 11.5's cases span
(`DEFAULT_START_RANGES`). As a TOML file:

    [start]                  # offsets from trim, in the state's unit (m, m/s, rad, rad/s)
    u = [-14, 14]
    psi = ["-pi", "pi"]      # a number, or arithmetic on numbers and pi as a string
    [parameters]             # relative spreads of parameter-file fields
    m = [-0.1, 0.1]

Samples are drawn over the unit cube of the ranged dimensions (those with low < high) by a
seeded scrambled Sobol sequence, a Latin hypercube (`scipy.stats.qmc`) or plain random numbers,
and scaled; the same seed gives the same samples on any machine.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import operator
from pathlib import Path

import numpy as np

from mjheli.errors import InputError, ParameterError
from mjheli.physics.params import LIMIT_FIELDS, UNITS, Params, read_toml
from mjheli.physics.state import STATE_NAMES

SAMPLERS = ("sobol", "lhs", "random")
DEFAULT_START_RANGES: dict[str, tuple[float, float]] = {
    "u": (-14.0, 14.0), "v": (-8.0, 8.0), "w": (-10.0, 30.0),  # m/s, body axes
    "phi": (-1.2, 1.2), "theta": (-1.2, 1.2), "psi": (-math.pi, math.pi),  # rad; any heading
    "p": (-1.0, 1.0), "q": (-1.0, 1.0), "r": (-1.0, 1.0),  # rad/s
}
_LIMITS = {name for pair in LIMIT_FIELDS for name in pair}
# The longest text `parse_number` reads: arithmetic such as "-pi/4 + 0.123456789" fits many times
# over, and within it no literal overflows a float and no nesting exhausts the parser.
MAX_NUMBER_LENGTH = 100
_OPERATORS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}


def parse_number(text: str) -> float:
    """A finite number written as arithmetic on literals and pi, e.g. "pi/4" or "-0.2", in at most
    MAX_NUMBER_LENGTH characters; InputError (a ValueError) otherwise."""
    if not isinstance(text, str):
        raise InputError(f"a number to read must be text such as \"pi/4\", got {text!r}")
    if len(text) > MAX_NUMBER_LENGTH:
        raise InputError(f"cannot read {text[:20]!r}... as a number: it is {len(text)} characters long, more than the "
                         f"{MAX_NUMBER_LENGTH} a number may take")
    if not text.strip():
        raise InputError("an empty value is not a number: give one, such as 10 or pi/4")

    def value(node: ast.AST) -> float:
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            return -value(node.operand) if isinstance(node.op, ast.USub) else value(node.operand)
        if isinstance(node, ast.BinOp) and type(node.op) in _OPERATORS:
            return _OPERATORS[type(node.op)](value(node.left), value(node.right))
        raise ValueError("only numbers, pi and + - * / are allowed")

    try:
        number = value(ast.parse(text, mode="eval").body)
    except (SyntaxError, ZeroDivisionError, ValueError) as error:
        raise InputError(f"cannot read {text!r} as a number: {error}") from None
    if not math.isfinite(number):
        raise InputError(f"{text!r} is not a finite number")
    return number


def _bound(value, where: str) -> float:
    if isinstance(value, str):
        try:
            return parse_number(value)
        except ValueError as error:
            raise InputError(f"{where}: {error}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: a bound must be a finite number or a string such as \"pi/2\", got {value!r}")
    return float(value)


def _range(entry, where: str) -> tuple[float, float]:
    if not (isinstance(entry, (list, tuple)) and len(entry) == 2):
        raise InputError(f"{where} must be [low, high], got {entry!r}")
    low, high = _bound(entry[0], where), _bound(entry[1], where)
    if low > high:
        raise InputError(f"{where} = [{low:g}, {high:g}]: low must not exceed high")
    if not math.isfinite(high - low):  # the samples are low + u * (high - low)
        raise InputError(f"{where} = [{low:g}, {high:g}]: the range is wider than the floating-point numbers can span")
    return low, high


def _within(bounds: tuple[float, float], limits: tuple[float, float], where: str, unit: str) -> None:
    """Refuse a range that leaves `limits`, stating them."""
    if bounds[0] < limits[0] or bounds[1] > limits[1]:
        raise InputError(f"{where} = [{bounds[0]:g}, {bounds[1]:g}] {unit}: it must lie within [{limits[0]:g}, {limits[1]:g}] {unit}")


# The conditions a campaign can range over (mjheli.flights.mission), with their units: the steady wind's
# speed at 20 ft and the azimuth it blows towards (clockwise from north).
CONDITION_UNITS = {"wind_speed": "m/s", "wind_direction": "rad"}
# What a range may span: winds up to a storm's (60 m/s, 117 kt), directions and start angles within
# a turn either way (every heading and attitude is there), spread factors 1 + x up to 10.
CONDITION_LIMITS = {"wind_speed": (0.0, 60.0), "wind_direction": (-2.0 * math.pi, 2.0 * math.pi)}
ANGLE_LIMITS = (-2.0 * math.pi, 2.0 * math.pi)
LARGEST_SPREAD = 9.0


@dataclasses.dataclass(frozen=True)
class Envelope:
    """Ranges of start offsets from trim (`start`, by state name), of relative parameter spreads
    (`parameters`, by parameter-file field) and of the flights' conditions (`conditions`, by a
    name of CONDITION_UNITS). Validated on construction."""

    start: dict[str, tuple[float, float]] = dataclasses.field(default_factory=lambda: dict(DEFAULT_START_RANGES))
    parameters: dict[str, tuple[float, float]] = dataclasses.field(default_factory=dict)
    conditions: dict[str, tuple[float, float]] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        start = {}
        for name, entry in self.start.items():
            if name not in STATE_NAMES:
                raise InputError(f"unknown start state {name!r}: the states are {', '.join(STATE_NAMES)}")
            start[name] = _range(entry, f"start range of {name}")
            if name in ("phi", "theta", "psi"):
                _within(start[name], ANGLE_LIMITS, f"start range of {name}", "rad")
        parameters = {}
        for name, entry in self.parameters.items():
            if name not in UNITS:
                raise InputError(f"unknown parameter {name!r}: spreads apply to the parameter file's fields")
            if name in _LIMITS:
                raise InputError(f"{name} cannot be spread: the controller saturates at the nominal file's actuator limits")
            low, high = _range(entry, f"spread of {name}")
            if low <= -1.0:
                raise InputError(f"spread of {name} = [{low:g}, {high:g}]: a factor 1 + x must stay positive (low > -1)")
            if high > LARGEST_SPREAD:
                raise InputError(f"spread of {name} = [{low:g}, {high:g}]: a factor 1 + x of at most {1 + LARGEST_SPREAD:g} "
                                 f"(high <= {LARGEST_SPREAD:g}) is a spread of one aircraft, not another aircraft")
            parameters[name] = (low, high)
        conditions = {}
        for name, entry in self.conditions.items():
            if name not in CONDITION_UNITS:
                raise InputError(f"unknown condition {name!r}: the conditions are {', '.join(CONDITION_UNITS)}")
            conditions[name] = _range(entry, f"range of {name}")
            if name == "wind_speed" and conditions[name][0] < 0.0:
                raise InputError(f"range of wind_speed = {list(conditions[name])}: a speed is not negative (turn wind_direction instead)")
            _within(conditions[name], CONDITION_LIMITS[name], f"range of {name}", CONDITION_UNITS[name])
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "parameters", parameters)
        object.__setattr__(self, "conditions", conditions)

    @property
    def dimensions(self) -> list[tuple[str, str, float, float]]:
        """The ranged dimensions (low < high) as (kind "start", "parameter" or "condition", name,
        low, high), starts in state order, then parameters in file order, then conditions: the
        columns of a sample."""
        starts = [("start", n, *self.start[n]) for n in STATE_NAMES if n in self.start]
        parameters = [("parameter", n, *self.parameters[n]) for n in UNITS if n in self.parameters]
        conditions = [("condition", n, *self.conditions[n]) for n in CONDITION_UNITS if n in self.conditions]
        return [d for d in starts + parameters + conditions if d[2] < d[3]]

    def to_dict(self) -> dict:
        return {"start": {n: list(r) for n, r in self.start.items()}, "parameters": {n: list(r) for n, r in self.parameters.items()},
                "conditions": {n: list(r) for n, r in self.conditions.items()}}

    def sample(self, count: int, seed: int, sampler: str = "sobol") -> np.ndarray:
        """(count, len(dimensions)) values drawn from the ranges, reproducible from `seed`."""
        if sampler not in SAMPLERS:
            raise InputError(f"sampler must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
        dimensions = self.dimensions
        if not dimensions:
            return np.empty((count, 0))
        from scipy.stats import qmc  # 0.35 s of import: paid by campaigns, not by every command

        d = len(dimensions)
        if sampler == "sobol":  # a power of two keeps the sequence balanced; its first `count` points
            unit = qmc.Sobol(d, scramble=True, seed=seed).random_base2(max(0, math.ceil(math.log2(max(count, 1)))))[:count]
        elif sampler == "lhs":
            unit = qmc.LatinHypercube(d, seed=seed).random(count)
        else:
            unit = np.random.default_rng(seed).random((count, d))
        low = np.array([dim[2] for dim in dimensions])
        high = np.array([dim[3] for dim in dimensions])
        return low + unit * (high - low)

    def starts(self, values: np.ndarray, trim_state: np.ndarray) -> np.ndarray:
        """(N, N_STATES) start states: `trim_state` plus the fixed offsets and the sampled ones (`values`
        from `sample`)."""
        starts = np.tile(np.asarray(trim_state, dtype=float), (len(values), 1))
        for name, (low, high) in self.start.items():
            if low == high:
                starts[:, STATE_NAMES.index(name)] += low
        for column, (kind, name, _, _) in enumerate(self.dimensions):
            if kind == "start":
                starts[:, STATE_NAMES.index(name)] += values[:, column]
        return starts

    def factors(self, values: np.ndarray) -> dict[str, np.ndarray]:
        """Per spread field, the (N,) factors 1 + x the flights' parameters are scaled by."""
        factors = {name: np.full(len(values), 1.0 + low) for name, (low, high) in self.parameters.items() if low == high}
        for column, (kind, name, _, _) in enumerate(self.dimensions):
            if kind == "parameter":
                factors[name] = 1.0 + values[:, column]
        return factors


    def condition_values(self, values: np.ndarray) -> dict[str, np.ndarray]:
        """Per condition of CONDITION_UNITS, the (N,) value each flight flies in (0 where not given)."""
        chosen = {name: np.full(len(values), self.conditions.get(name, (0.0, 0.0))[0]) for name in CONDITION_UNITS}
        for column, (kind, name, _, _) in enumerate(self.dimensions):
            if kind == "condition":
                chosen[name] = values[:, column]
        return chosen


def flight_params(nominal: Params, factors: dict[str, np.ndarray], index: int) -> Params:
    """The parameters flight `index` flies: the nominal fields times their factors. A set that the
    parameter checks refuse (e.g. inertias that break the triangle inequality) is an InputError
    naming the flight."""
    if not factors:
        return nominal
    unset = [name for name in factors if getattr(nominal, name) is None]
    if unset:
        raise InputError(f"cannot spread {', '.join(unset)}: {nominal.label} does not use them")
    zero = [name for name in factors if getattr(nominal, name) == 0.0]
    if zero:  # nominal x (1 + x) would fly the nominal in every flight
        raise InputError(f"cannot spread {', '.join(zero)}: {nominal.label} has them at 0, which a relative spread leaves at 0; "
                         "set a nominal value in a parameter file (--params) or spread another field")
    try:
        return nominal.replace(**{name: getattr(nominal, name) * float(f[index]) for name, f in factors.items()})
    except ParameterError as error:
        spread = ", ".join(f"{name} x {float(f[index]):.6g}" for name, f in factors.items())
        raise InputError(f"flight {index} ({spread}) has parameters the model refuses: {error}; narrow the spreads") from None


def load_envelope(path: str | Path) -> Envelope:
    """An envelope from a TOML file with [start], [parameters] and [conditions] tables (any may be
    left out; a missing [start] means no start offsets, not the default)."""
    path = Path(path)
    try:
        document = read_toml(path, "the envelope file")
    except ParameterError as error:
        raise InputError(str(error)) from None
    unknown = sorted(set(document) - {"start", "parameters", "conditions"})
    if unknown:
        raise InputError(f"{path}: unknown table(s) {', '.join(unknown)}: an envelope has [start], [parameters] and [conditions]")
    for table in ("start", "parameters", "conditions"):
        if not isinstance(document.get(table, {}), dict):
            raise InputError(f"{path}: [{table}] must be a table of name = [low, high]")
    try:
        return Envelope(start=document.get("start", {}), parameters=document.get("parameters", {}),
                        conditions=document.get("conditions", {}))
    except InputError as error:
        raise InputError(f"{path}: {error}") from None
