"""The R-50 identified from flight data beside mjheli's linearisations of parameter files.

    python scripts/flight_id.py [--params FILE.toml ...] [--figures DIR]

Prints the derivatives of the flight-validation issue for the identified model and each file
(default: models/r50-flight.toml and the report's models/r50.toml; SI units; damping derivatives
quasi-static, docs/model.md section 14), the coupled roll and pitch modes, the eigenvalues of
every model, and writes Bode plots of roll rate per lateral cyclic and pitch rate per
longitudinal cyclic (bode_roll.png, bode_pitch.png). The identified model's inputs are stick
deflections and mjheli's blade angles, and the gearing between them is not published, so each
magnitude curve is drawn relative to its value at 1 rad/s: the plots compare shapes (modes,
roll-off), not gains. Both are drawn in mjheli's input signs (`STICK_SIGN`): the identified
model's d_lon is positive stick forward, nose down, so the pitch plot uses -d_lon.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mjheli.control.identified import INPUTS, STATES, compare, identified_model
from mjheli.control.linear import linearise
from mjheli.physics.params import MODEL_DIR, Params, load_params
from mjheli.physics.state import INPUT_NAMES

FREQUENCIES = np.logspace(-1, 2, 400)  # rad/s
REFERENCE_FREQUENCY = 1.0  # rad/s, where the magnitude curves are put at 0 dB
DEFAULT_MODELS = (MODEL_DIR / "r50-flight.toml", MODEL_DIR / "r50.toml")
CHANNELS = {  # figure -> (identified output, input), (mjheli output, input)
    "roll": (("p", "d_lat"), ("p", "u_lat")),
    "pitch": (("q", "d_lon"), ("q", "u_long")),
}
# The sign that puts each identified stick in mjheli's convention. Positive d_lon is the stick
# forward, nose down: Alon = -0.1004 rad/stick tilts the tip-path plane forward (a < 0, since
# Xa = -g) and Ma = 82.57 1/s^2 > 0, so the first pitch acceleration is Ma Alon / Tf = -179 rad/s^2
# per stick; mjheli's u_long (the report's B_SP) pitches the nose up. d_lat and u_lat both roll right.
STICK_SIGN = {"d_lat": 1.0, "d_lon": -1.0}


def frequency_response(A, B, output: int, column: int, frequencies=FREQUENCIES) -> np.ndarray:
    """x' = A x + B u: the complex response of state `output` to input `column` at each frequency."""
    identity = np.eye(A.shape[0])
    return np.array([np.linalg.solve(1j * w * identity - A, B[:, column])[output] for w in frequencies])


def modes(A) -> list[str]:
    """The eigenvalues as text, each with natural frequency and damping ratio, slowest first."""
    lines = []
    for value in sorted(np.linalg.eigvals(A), key=lambda z: (abs(z), z.imag)):
        if value.imag < -1e-12:
            continue  # a pair is written once, as +-
        frequency = abs(value)
        damping = -value.real / frequency if frequency > 0 else float("nan")
        pair = f" +- {value.imag:.3f}j" if value.imag > 1e-12 else ""
        lines.append(f"  {value.real:9.3f}{pair:<14}  wn {frequency:8.3f} rad/s  zeta {damping:6.3f}")
    return lines


def short_name(params: Params) -> str:
    """A column title: the parameter file's name (or how the set was made)."""
    return Path(params.source).name if params.source else params.label


def default_models() -> list[Params]:
    return [load_params(path) for path in DEFAULT_MODELS]


def report(models: list[Params] | None = None) -> str:
    """The comparison table, then the eigenvalues of the identified model and of each of `models`."""
    models = default_models() if models is None else models
    comparisons = [compare(params) for params in models]
    header = f"{'':10}{'identified':>12}" + "".join(f"{short_name(p):>18}" for p in models)
    rows = [header + "  unit"]
    for k, first in enumerate(comparisons[0]):
        values = ["none" if c[k].mjheli is None else f"{c[k].mjheli:.4g}" for c in comparisons]
        rows.append(f"{first.name:10}{first.identified:>12.4g}" + "".join(f"{v:>18}" for v in values) + f"  {first.unit}")
    notes = [f"  {c.name}: {c.how}" for c in comparisons[0] if not c.name.startswith("zeta")]
    eigenvalues = ["eigenvalues, identified R-50:", *modes(identified_model().A)]
    for params in models:
        eigenvalues += ["", f"eigenvalues, {short_name(params)}:", *modes(linearise(params).A)]
    title = "the R-50 identified from flight data (models/r50-flight-id) and mjheli's linearisations about hover"
    return "\n".join([title, "", *rows, "", "how mjheli's numbers are obtained:", *notes, "", *eigenvalues])


def bode_figures(directory: str | Path, models: list[Params] | None = None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    models = default_models() if models is None else models
    identified, linear = identified_model(), [(short_name(p), linearise(p)) for p in models]
    written = []
    for name, ((id_out, id_in), (our_out, our_in)) in CHANNELS.items():
        sign = STICK_SIGN[id_in]
        stick = id_in if sign > 0 else f"-{id_in}"
        curves = [(f"identified R-50 ({id_out} / {stick})", identified.A, sign * identified.B, STATES.index(id_out), INPUTS.index(id_in))]
        curves += [(f"{label} ({our_out} / {our_in})", m.A, m.B, m.index(our_out), INPUT_NAMES.index(our_in)) for label, m in linear]
        figure, (magnitude, phase) = plt.subplots(2, 1, sharex=True, figsize=(7, 6), layout="constrained")
        for label, A, B, output, column in curves:
            response = frequency_response(A, B, output, column)
            at_reference = abs(frequency_response(A, B, output, column, [REFERENCE_FREQUENCY])[0])
            magnitude.semilogx(FREQUENCIES, 20 * np.log10(np.abs(response) / at_reference), label=label)
            degrees = np.degrees(np.unwrap(np.angle(response)))
            at_reference_phase = np.interp(np.log(REFERENCE_FREQUENCY), np.log(FREQUENCIES), degrees)
            phase.semilogx(FREQUENCIES, degrees - 360.0 * np.round(at_reference_phase / 360.0), label=label)  # the turn at 1 rad/s
        magnitude.set_ylabel(f"magnitude [dB re {REFERENCE_FREQUENCY:g} rad/s]")
        phase.set_ylabel("phase [deg]")
        phase.set_xlabel("frequency [rad/s]")
        for axis in (magnitude, phase):
            axis.grid(True, which="both", alpha=0.3)
        magnitude.legend()
        title = f"{name} rate per {'lateral' if name == 'roll' else 'longitudinal'} cyclic"
        if sign < 0:
            title += f"\nthe identified {id_in} negated: mjheli's sign, positive {our_in} pitches the nose up"
        figure.suptitle(title)
        path = directory / f"bode_{name}.png"
        figure.savefig(path, dpi=90)
        plt.close(figure)
        written.append(path)
    return written


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, action="append", default=None,
                        help="a parameter file to compare (repeatable; default: models/r50-flight.toml and models/r50.toml)")
    parser.add_argument("--figures", type=Path, default=None, help="write the Bode plots there")
    args = parser.parse_args(argv)
    models = None if args.params is None else [load_params(path) for path in args.params]
    print(report(models))
    if args.figures is not None:
        for path in bode_figures(args.figures, models):
            print(path)


if __name__ == "__main__":
    main()
