"""The R-50 identified from flight data beside mjheli's linearisation of a parameter file.

    python scripts/flight_id.py [--params FILE.toml] [--figures DIR]

Prints the derivatives of the flight-validation issue for both models (SI units; damping
derivatives quasi-static, docs/model.md section 14), the eigenvalues of both, and writes Bode
plots of roll rate per lateral cyclic and pitch rate per longitudinal cyclic (bode_roll.png,
bode_pitch.png). The identified model's inputs are stick deflections and mjheli's blade angles,
and the gearing between them is not published, so each magnitude curve is drawn relative to its
value at 1 rad/s: the plots compare shapes (modes, roll-off), not gains.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mjheli.identified import INPUTS, STATES, compare, identified_model
from mjheli.linear import linearise
from mjheli.params import R50, load_params
from mjheli.state import INPUT_NAMES

FREQUENCIES = np.logspace(-1, 2, 400)  # rad/s
REFERENCE_FREQUENCY = 1.0  # rad/s, where the magnitude curves are put at 0 dB
CHANNELS = {  # figure -> (identified output, input), (mjheli output, input)
    "roll": (("p", "d_lat"), ("p", "u_lat")),
    "pitch": (("q", "d_lon"), ("q", "u_long")),
}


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


def report(params=R50) -> str:
    rows = [f"{'':6}{'identified R-50':>17}{'mjheli':>12}  unit    how mjheli's is obtained"]
    for c in compare(params):
        ours = "none" if c.mjheli is None else f"{c.mjheli:.4g}"
        rows.append(f"{c.name:6}{c.identified:>17.4g}{ours:>12}  {c.unit:7} {c.how}")
    ours = linearise(params)
    return "\n".join([f"identified R-50 (models/r50-flight-id) and mjheli ({params.label})", "", *rows, "",
                      "eigenvalues, identified R-50:", *modes(identified_model().A), "",
                      "eigenvalues, mjheli:", *modes(ours.A)])


def bode_figures(directory: str | Path, params=R50) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    identified, ours = identified_model(), linearise(params)
    written = []
    for name, ((id_out, id_in), (our_out, our_in)) in CHANNELS.items():
        curves = (
            (f"identified R-50 ({id_out} / {id_in})", identified.A, identified.B, STATES.index(id_out), INPUTS.index(id_in)),
            (f"mjheli ({our_out} / {our_in})", ours.A, ours.B, ours.index(our_out), INPUT_NAMES.index(our_in)),
        )
        figure, (magnitude, phase) = plt.subplots(2, 1, sharex=True, figsize=(7, 6), layout="constrained")
        for label, A, B, output, column in curves:
            response = frequency_response(A, B, output, column)
            at_reference = abs(frequency_response(A, B, output, column, [REFERENCE_FREQUENCY])[0])
            magnitude.semilogx(FREQUENCIES, 20 * np.log10(np.abs(response) / at_reference), label=label)
            phase.semilogx(FREQUENCIES, np.degrees(np.unwrap(np.angle(response))), label=label)
        magnitude.set_ylabel(f"magnitude [dB re {REFERENCE_FREQUENCY:g} rad/s]")
        phase.set_ylabel("phase [deg]")
        phase.set_xlabel("frequency [rad/s]")
        for axis in (magnitude, phase):
            axis.grid(True, which="both", alpha=0.3)
        magnitude.legend()
        figure.suptitle(f"{name} rate per {'lateral' if name == 'roll' else 'longitudinal'} cyclic")
        path = directory / f"bode_{name}.png"
        figure.savefig(path, dpi=90)
        plt.close(figure)
        written.append(path)
    return written


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=None, help="mjheli's parameter file (default: the report's R-50)")
    parser.add_argument("--figures", type=Path, default=None, help="write the Bode plots there")
    args = parser.parse_args(argv)
    params = R50 if args.params is None else load_params(args.params)
    print(report(params))
    if args.figures is not None:
        for path in bode_figures(args.figures, params):
            print(path)


if __name__ == "__main__":
    main()
