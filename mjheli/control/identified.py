"""The Yamaha R-50 hover model identified from flight data (Mettler, Tischler and Kanade, 1999/2002).

`models/r50-flight-id/hover_model.csv` (with its sources) holds its 40 parameters in the paper's units (ft, s, rad;
inputs are normalised stick deflections). `identified_model()` assembles them, in SI units, into
the linear model x' = A x + B u with the paper's 13 states (the body velocities and rates, roll and
pitch, the main rotor's and the stabilizer bar's flapping, the yaw-rate gyro's feedback state) and
its four stick inputs; docs/model.md section 14 gives the equations.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path
from typing import NamedTuple

import numpy as np

from mjheli.control.linear import PAPER_STATES, flapping_held_jacobian, linearise
from mjheli.errors import ParameterError
from mjheli.physics.params import MODEL_DIR, R50, Params
from mjheli.physics.state import control_rotor_states

SOURCE = MODEL_DIR / "r50-flight-id" / "hover_model.csv"
FOOT = 0.3048  # m
STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta", "a", "b", "c", "d", "r_fb")
INPUTS = ("d_lat", "d_lon", "d_ped", "d_col")  # stick deflections, -1 to 1
# The factor from each of the file's units to SI (velocities in m/s instead of ft/s).
_TO_SI = {
    "1/s": 1.0, "1/s^2": 1.0, "s": 1.0, "1": 1.0, "rad/stick": 1.0, "rad/s^2/stick": 1.0,
    "ft/s^2/rad": FOOT, "ft/s^2/(rad/s)": FOOT, "ft/s^2/stick": FOOT, "rad/s^2/(ft/s)": 1.0 / FOOT,
}


@dataclasses.dataclass(frozen=True)
class IdentifiedModel:
    """The identified hover model in SI units: `parameters` by the paper's names, and A, B."""

    parameters: dict[str, float]
    A: np.ndarray  # (13, 13), states STATES
    B: np.ndarray  # (13, 4), inputs INPUTS


def load_parameters(path: str | Path = SOURCE) -> dict[str, float]:
    """The file's parameters converted to SI (velocities in m/s), by name."""
    path = Path(path)
    try:
        with path.open(encoding="utf-8", newline="") as file:
            rows = list(csv.DictReader(file))
    except OSError as error:
        raise ParameterError(f"{path}: cannot read the identified model: {error}") from None
    parameters = {}
    for row in rows:
        unit = row["unit"]
        if unit not in _TO_SI:
            raise ParameterError(f"{path}: parameter {row['name']} has unit {unit!r}, which mjheli cannot convert")
        parameters[row["name"]] = float(row["value"]) * _TO_SI[unit]
    return parameters


def identified_model(path: str | Path = SOURCE) -> IdentifiedModel:
    """A and B of the identified model, from the equations of the file's README."""
    k = load_parameters(path)
    g = -k["Xa"]  # the paper writes Xa = -g (and Yb = g)
    A, B = np.zeros((13, 13)), np.zeros((13, 4))
    i = {name: n for n, name in enumerate(STATES)}
    j = {name: n for n, name in enumerate(INPUTS)}

    def row(state: str, **terms: float) -> None:
        for name, value in terms.items():
            if name in j:
                B[i[state], j[name]] = value
            else:
                A[i[state], i[name]] = value

    row("u", u=k["Xu"], theta=-g, a=k["Xa"])
    row("v", v=k["Yv"], phi=g, b=k["Yb"], d_ped=k["Yped"])
    row("w", a=k["Za"], b=k["Zb"], w=k["Zw"], r=k["Zr"], d_col=k["Zcol"])
    row("p", u=k["Lu"], v=k["Lv"], w=k["Lw"], b=k["Lb"])
    row("q", u=k["Mu"], v=k["Mv"], w=k["Mw"], a=k["Ma"], d_col=k["Mcol"])
    row("r", v=k["Nv"], p=k["Np"], w=k["Nw"], r=k["Nr"], r_fb=k["Nrfb"], d_ped=k["Nped"], d_col=k["Ncol"])
    row("r_fb", r=k["Kr"], r_fb=k["Krfb"])
    tf, ts = k["Tf"], k["Ts"]
    row("a", q=-1.0, a=-1.0 / tf, b=k["Ab"] / tf, c=k["Ac"] / tf, d_lat=k["Alat"] / tf, d_lon=k["Alon"] / tf)
    row("b", p=-1.0, b=-1.0 / tf, a=k["Ba"] / tf, d=k["Bd"] / tf, d_lat=k["Blat"] / tf, d_lon=k["Blon"] / tf)
    row("c", q=-1.0, c=-1.0 / ts, d_lon=k["Clon"] / ts)
    row("d", p=-1.0, d=-1.0 / ts, d_lat=k["Dlat"] / ts)
    row("phi", p=1.0)
    row("theta", q=1.0)
    return IdentifiedModel(parameters=k, A=A, B=B)


def quasi_static(A: np.ndarray, names: tuple[str, ...], fast: set[str]) -> tuple[np.ndarray, tuple[str, ...]]:
    """A with the `fast` states eliminated at equilibrium (their derivatives zero):
    A_qs = A_ss - A_sf A_ff^-1 A_fs, and the names of the states that remain."""
    slow = [k for k, name in enumerate(names) if name not in fast]
    quick = [k for k, name in enumerate(names) if name in fast]
    reduced = A[np.ix_(slow, slow)] - A[np.ix_(slow, quick)] @ np.linalg.solve(A[np.ix_(quick, quick)], A[np.ix_(quick, slow)])
    return reduced, tuple(names[k] for k in slow)


IDENTIFIED_ROTOR = {"a", "b", "c", "d"}
MJHELI_ROTOR = {"beta_CR1s", "beta_CR1c", "beta_CR1s_dot", "beta_CR1c_dot", "beta_1s", "beta_1c"}  # those a model has
# The body's band: oscillatory modes between these frequencies are rotor-fuselage modes (below
# it, the slow attitude and speed modes; above it, the rotors' own near Omega).
MODE_BAND = (2.0, 40.0)  # rad/s


class Mode(NamedTuple):
    frequency: float  # rad/s, natural frequency
    damping: float  # damping ratio
    eigenvalue: complex


def rotor_fuselage_modes(A: np.ndarray, names: tuple[str, ...]) -> dict[str, Mode]:
    """The coupled roll and pitch rotor-fuselage modes of a model x' = A x with states `names`: of
    the oscillatory modes in `MODE_BAND`, the least damped one whose eigenvector moves p more than
    q ("roll"), and likewise for q ("pitch")."""
    values, vectors = np.linalg.eig(A)
    p, q = names.index("p"), names.index("q")
    found: dict[str, Mode] = {}
    for value, vector in zip(values, vectors.T):
        frequency = abs(value)
        if value.imag <= 0.0 or not MODE_BAND[0] <= frequency <= MODE_BAND[1]:
            continue
        axis = "roll" if abs(vector[p]) > abs(vector[q]) else "pitch"
        mode = Mode(float(frequency), float(-value.real / frequency), complex(value))
        if axis not in found or mode.damping < found[axis].damping:
            found[axis] = mode
    return found
DAMPING = (("Xu", "u", "u"), ("Yv", "v", "v"), ("Zw", "w", "w"), ("Lp", "p", "p"), ("Mq", "q", "q"), ("Nr", "r", "r"))


@dataclasses.dataclass(frozen=True)
class Comparison:
    """One quantity of both models: the identified value, mjheli's (None where its model has no
    counterpart), the unit and how mjheli's was obtained."""

    name: str
    identified: float
    mjheli: float | None
    unit: str
    how: str


def compare(params: Params | None = None) -> list[Comparison]:
    """The quantities of the flight-validation issue for the identified model and for mjheli's
    linearisation of `params` (default the report's R-50) about its hover trim."""
    params = R50 if params is None else params
    identified = identified_model()
    k = identified.parameters
    ident_qs, ident_names = quasi_static(identified.A, STATES, IDENTIFIED_ROTOR)
    model = linearise(params)
    ours_qs, our_names = quasi_static(model.A, model.state_names, MJHELI_ROTOR & set(model.state_names))
    flybar = [model.index(name) for name in control_rotor_states(params)]
    flybar_poles = np.linalg.eigvals(model.A[np.ix_(flybar, flybar)])
    if params.first_order_flapping:  # the tip-path plane is a state: read its row and the moments' columns
        tf = float(-1.0 / model.A[model.index("beta_1s"), model.index("beta_1s")])
        lb = float(model.A[model.index("p"), model.index("beta_1s")])
        ma = float(model.A[model.index("q"), model.index("beta_1c")])
        tf_how, moment_how = "main-rotor flapping time constant; mjheli: -1 / A[beta_1s, beta_1s]", "mjheli: A[p, beta_1s]"
    else:
        held, _ = flapping_held_jacobian(params)
        tf, lb = None, float(held[PAPER_STATES.index("p"), PAPER_STATES.index("beta_1s")])
        ma = float(held[PAPER_STATES.index("q"), PAPER_STATES.index("beta_1c")])
        tf_how = "main-rotor flapping time constant; this model's flapping is algebraic"
        moment_how = "mjheli: thrust and inflow re-solved, flapping held"
    rows = [
        Comparison("Tf", k["Tf"], tf, "s", tf_how),
        Comparison("Ts", k["Ts"], float(-1.0 / flybar_poles.real.max()), "s",
                   "stabilizer-bar time constant; mjheli: -1 / real part of the flybar's slowest pole"),
        Comparison("Lb", k["Lb"], lb, "1/s^2", f"roll acceleration per rad of lateral flapping; {moment_how}"),
        Comparison("Ma", k["Ma"], ma, "1/s^2", "pitch acceleration per rad of longitudinal flapping"),
    ]
    for name, row, column in DAMPING:
        rows.append(Comparison(
            name, float(ident_qs[ident_names.index(row), ident_names.index(column)]),
            float(ours_qs[our_names.index(row), our_names.index(column)]), "1/s",
            "quasi-static: the rotor states eliminated (docs/model.md section 14)",
        ))
    ident_modes, our_modes = rotor_fuselage_modes(identified.A, STATES), rotor_fuselage_modes(model.A, model.state_names)
    band = f"{MODE_BAND[0]:g}-{MODE_BAND[1]:g} rad/s"
    for axis in ("roll", "pitch"):
        ours = our_modes.get(axis)
        rows.append(Comparison(f"wn_{axis}", ident_modes[axis].frequency, None if ours is None else ours.frequency, "rad/s",
                               f"natural frequency of the {axis} rotor-fuselage mode (the least damped in {band})"))
        rows.append(Comparison(f"zeta_{axis}", ident_modes[axis].damping, None if ours is None else ours.damping, "1",
                               "its damping ratio (negative: unstable)"))
    return rows
