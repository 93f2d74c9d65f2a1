"""Figures of trims across the envelope (matplotlib, the `figures` extra): the classic trim curves
against airspeed, and the root locus of the linearisations at those trims (docs/model.md 19)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mjheli.control.trim import TrimResult
from mjheli.physics.state import PHI, THETA, U_COL, U_LAT, U_LONG, U_PED

# (title, unit, value of a trim): the panels of the trim curves
CURVES = (
    ("collective u_col", "deg", lambda t: math.degrees(t.inputs[U_COL])),
    ("longitudinal cyclic u_long", "deg", lambda t: math.degrees(t.inputs[U_LONG])),
    ("lateral cyclic u_lat", "deg", lambda t: math.degrees(t.inputs[U_LAT])),
    ("pedal u_ped", "N or deg", None),  # N in the report's tail rotor, a blade pitch with the blade-element one
    ("pitch theta", "deg", lambda t: math.degrees(t.state[THETA])),
    ("roll phi", "deg", lambda t: math.degrees(t.state[PHI])),
    ("main-rotor power", "W", lambda t: t.power),
    ("induced velocity v_i", "m/s", lambda t: t.induced_velocity),
)
MIN_SPAN = 0.1  # the least range of a panel's axis, in its unit


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def trim_curves(sweeps: dict[str, list[TrimResult]], path: str | Path, *, pedal_in_degrees: dict[str, bool] | None = None,
                title: str = "trim across airspeed") -> Path:
    """Draw the trims of each sweep ({label: trims}) against airspeed into `path` (a PNG): the
    panels of CURVES. `pedal_in_degrees` says per label whether its pedal is a blade pitch (drawn
    in degrees) or the report's force (drawn in N)."""
    plt = _pyplot()
    pedal_in_degrees = pedal_in_degrees or {}
    figure, axes = plt.subplots(4, 2, sharex=True, figsize=(9, 10), layout="constrained")
    for axis, (name, unit, value) in zip(axes.flat, CURVES):
        for label, trims in sweeps.items():
            speeds = [t.speed for t in trims]
            if value is None:
                degrees = pedal_in_degrees.get(label, False)
                values = [math.degrees(t.inputs[U_PED]) if degrees else t.inputs[U_PED] for t in trims]
            else:
                values = [value(t) for t in trims]
            axis.plot(speeds, values, marker=".", label=label)
        axis.set_title(f"{name} [{unit}]", fontsize=10)
        axis.grid(True, alpha=0.3)
        low, high = axis.get_ylim()
        if high - low < MIN_SPAN:  # a curve that stays at 0 (the report's lateral cyclic) shows as flat, not as its rounding
            middle = 0.5 * (low + high)
            axis.set_ylim(middle - MIN_SPAN / 2, middle + MIN_SPAN / 2)
    for axis in axes[-1]:
        axis.set_xlabel("airspeed V [m/s]")
    axes.flat[0].legend(fontsize=8)
    return _saved(plt, figure, title, path)


def root_locus(loci: dict[str, tuple[np.ndarray, np.ndarray]], path: str | Path, *, title: str = "modes across airspeed") -> Path:
    """Draw each locus ({label: (speeds, eigenvalues (speeds, n))}) into `path` (a PNG), the points
    coloured by speed, hover ringed: the whole plane beside a zoom on the slow modes (|s| < 3 1/s)."""
    plt = _pyplot()
    figure, (whole, slow) = plt.subplots(1, 2, figsize=(12, 5.5), layout="constrained")
    markers = "o^sv"
    scatter = None
    for k, (label, (speeds, eigenvalues)) in enumerate(loci.items()):
        speeds = np.repeat(np.asarray(speeds, dtype=float), eigenvalues.shape[1])
        values = eigenvalues.ravel()
        for axis in (whole, slow):
            scatter = axis.scatter(values.real, values.imag, c=speeds, cmap="viridis", s=14, marker=markers[k % len(markers)],
                                   label=label)
            hover = eigenvalues[0]
            axis.scatter(hover.real, hover.imag, facecolors="none", edgecolors="red", s=60, linewidths=0.8)
    slow.set_xlim(-3.0, 1.5)
    slow.set_ylim(-3.0, 3.0)
    for axis, name in ((whole, "all modes"), (slow, "slow modes (hover ringed in red)")):
        axis.axvline(0.0, color="black", linewidth=0.8)
        axis.axhline(0.0, color="grey", linewidth=0.5)
        axis.set_xlabel("real part [1/s]")
        axis.set_ylabel("imaginary part [rad/s]")
        axis.set_title(name, fontsize=10)
        axis.grid(True, alpha=0.3)
    whole.legend(fontsize=8)
    figure.colorbar(scatter, ax=slow, label="airspeed V [m/s]")
    return _saved(plt, figure, title, path)


def _saved(plt, figure, title: str, path: str | Path) -> Path:
    """`figure` titled and written to `path` (a PNG, its folder made), then closed."""
    figure.suptitle(title)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path
