"""Trim and modes across the envelope: the trim curves and the root locus over 0-20 m/s.

    python scripts/trim_sweep.py [--figures docs/figures] [--step 1]

Trims models/r50-flight.toml and the report's models/r50.toml in straight, level flight at each
airspeed (`mjheli.control.trim.trim_sweep`), linearises at each trim (`modes_across_speed`), prints
the modes of each file at 0, 5, 10, 15 and 20 m/s, each followed from hover along the sweep
(nearest eigenvalue from one speed to the next), and the unstable ones; draws
trim_curves.png (both files) and root_locus.png (both files) into --figures.
scripts/readme_tables.py --trim writes the table into the README.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from mjheli.control.linear import modes_across_speed
from mjheli.control.trim import sweep_speeds, trim_sweep
from mjheli.control.trim_figures import root_locus, trim_curves
from mjheli.physics.params import MODEL_DIR, load_params

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"
MODELS = {"r50-flight.toml": MODEL_DIR / "r50-flight.toml", "r50.toml": MODEL_DIR / "r50.toml"}
SHOWN = (0.0, 5.0, 10.0, 15.0, 20.0)  # m/s, the table's columns


def followed(eigenvalues: np.ndarray) -> np.ndarray:
    """The eigenvalues (speeds, n) with each column one mode: row k + 1 reordered to match row k
    by the least total distance (a mode moves little from one speed to the next)."""
    tracked = [eigenvalues[0]]
    for row in eigenvalues[1:]:
        _, order = linear_sum_assignment(np.abs(tracked[-1][:, None] - row[None, :]))
        tracked.append(row[order])
    return np.array(tracked)


def _cell(value: complex) -> str:
    if abs(value.imag) < 1e-9:
        return f"{value.real:.3f}"
    return f"{value.real:.3f} {'+' if value.imag > 0 else '-'} {abs(value.imag):.3f}j"


def mode_table(name: str, speeds: np.ndarray, eigenvalues: np.ndarray) -> str:
    """A markdown table of one file's modes at SHOWN speeds, one row per mode (a pair once while it stays
    one), slowest at hover first, with the speeds at which it is unstable (real part above 1e-6)."""
    tracked = followed(eigenvalues)
    columns = [int(np.argmin(np.abs(speeds - s))) for s in SHOWN]
    lines = [f"| {name}: mode at hover [1/s] | " + " | ".join(f"{speeds[c]:g} m/s" for c in columns) + " | unstable at |",
             "|---" * (len(columns) + 2) + "|"]
    for k in sorted(range(tracked.shape[1]), key=lambda k: (abs(tracked[0, k]), tracked[0, k].imag)):
        if np.all(tracked[:, k].imag < -1e-9):
            continue  # a pair that stays one is shown once, by its upper member; one that splits, both

        unstable = speeds[tracked[:, k].real > 1e-6]
        where = "none" if unstable.size == 0 else f"{unstable.min():g}-{unstable.max():g} m/s"
        lines.append(f"| {_cell(tracked[0, k])} | " + " | ".join(_cell(tracked[c, k]) for c in columns) + f" | {where} |")
    return "\n".join(lines)


def run(step: float = 1.0, figures: Path | None = FIGURES) -> str:
    speeds = sweep_speeds(0.0, 20.0, step)
    params = {name: load_params(path) for name, path in MODELS.items()}
    tables, loci, sweeps = [], {}, {}
    for name, p in params.items():
        sweep = trim_sweep(p, speeds)
        if sweep.failure is not None:
            raise sweep.failure
        sweeps[name] = sweep.trims
        loci[name] = (speeds, modes_across_speed(p, speeds))
        tables.append(mode_table(name, speeds, loci[name][1]))
    if figures is not None:
        trim_curves(sweeps, Path(figures) / "trim_curves.png", pedal_in_degrees={n: p.blade_element_tail_rotor for n, p in params.items()},
                    title="trim in straight and level flight (pedal: N for r50.toml, deg of tail pitch for r50-flight.toml)")
        root_locus(loci, Path(figures) / "root_locus.png", title="modes of the linearisations at the trims, 0-20 m/s")
    return "\n\n".join(tables)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", type=Path, default=FIGURES, help="where to draw the figures (default docs/figures)")
    parser.add_argument("--step", type=float, default=1.0, help="the sweep's speed step [m/s] (default 1)")
    args = parser.parse_args(argv)
    print(run(args.step, args.figures))


if __name__ == "__main__":
    main()
