"""Figures of a campaign's table (matplotlib, the `figures` extra): where in the envelope each
design recovers, and how long it takes.

A region-of-attraction map bins the flights by two sampled start offsets and colours each bin by
the share that reached hover; every other dimension is averaged over its range, so a map is the
projection of the envelope onto that plane, not a slice at zero. The colours are classes of that
share, finer towards 100 % (where a good design's bins lie) and the same for every design, so that
95 % and 100 % look different and the maps of two designs compare.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

# (x, y) pairs of sampled start offsets, as the campaign issue asks: heading against pitch,
# velocity against roll and pitch, climb against pitch.
MAP_PAIRS = (("psi", "theta"), ("u", "theta"), ("v", "phi"), ("w", "theta"))
BINS = 16
# Where each class of the share reaching hover begins; the last holds exactly 100 %.
SHARE_CLASSES = (0.0, 0.5, 0.8, 0.9, 0.95, 0.99, 1.0)
SHARE_LABELS = ("< 50 %", "50-80 %", "80-90 %", "90-95 %", "95-99 %", "99-<100 %", "100 %")
_CLASS_COLOURS = (0.0, 0.2, 0.35, 0.5, 0.68, 0.82, 1.0)  # positions on the red-yellow-green map
_UNITS = {"u": "m/s", "v": "m/s", "w": "m/s", "phi": "rad", "theta": "rad", "psi": "rad", "p": "rad/s", "q": "rad/s", "r": "rad/s"}


def recovery_map(table: pa.Table, x: str, y: str, bins: int = BINS) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(share, flights, x edges, y edges): per (x, y) bin of the start offsets, the share of the
    flights in it that reached hover (NaN where none flew) and how many flew."""
    xs, ys = table[f"start_{x}"].to_numpy(), table[f"start_{y}"].to_numpy()
    hover = np.array(table["outcome"].to_pylist()) == "hover"
    edges = (np.linspace(xs.min(), xs.max(), bins + 1), np.linspace(ys.min(), ys.max(), bins + 1))
    flights, _, _ = np.histogram2d(xs, ys, bins=edges)
    recovered, _, _ = np.histogram2d(xs[hover], ys[hover], bins=edges)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(flights > 0, recovered / flights, np.nan)
    return share, flights, *edges


def share_class(share: np.ndarray) -> np.ndarray:
    """The index in SHARE_CLASSES of the class each share falls in (NaN, a bin nobody flew, stays NaN)."""
    share = np.asarray(share, dtype=float)
    return np.where(np.isnan(share), np.nan, np.digitize(share, SHARE_CLASSES[1:]))


def write_figures(table: pa.Table, directory: str | Path) -> list[Path]:
    """roa_<design>.png (the maps of MAP_PAIRS whose columns the table has) and time_to_hover.png;
    returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    colours = ListedColormap(plt.get_cmap("RdYlGn")(_CLASS_COLOURS))
    classes = BoundaryNorm(np.arange(len(SHARE_CLASSES) + 1) - 0.5, len(SHARE_CLASSES))
    designs = list(dict.fromkeys(table["design"].to_pylist()))
    pairs = [(x, y) for x, y in MAP_PAIRS if f"start_{x}" in table.column_names and f"start_{y}" in table.column_names]
    written = []
    for design in designs:
        mine = table.filter(pc.equal(table["design"], design))
        if not pairs:
            break
        columns = min(2, len(pairs))
        rows = -(-len(pairs) // columns)
        figure, axes = plt.subplots(rows, columns, figsize=(4.5 * columns + 1, 4 * rows), squeeze=False, layout="constrained")
        for axis in axes.flat[len(pairs):]:
            axis.set_visible(False)
        for axis, (x, y) in zip(axes.flat, pairs):
            share, _, x_edges, y_edges = recovery_map(mine, x, y)
            image = axis.pcolormesh(x_edges, y_edges, share_class(share).T, cmap=colours, norm=classes)
            axis.set_xlabel(f"{x} offset [{_UNITS.get(x, '')}]")
            axis.set_ylabel(f"{y} offset [{_UNITS.get(y, '')}]")
        bar = figure.colorbar(image, ax=axes.ravel().tolist(), label="share of the bin's flights reaching hover")
        bar.set_ticks(range(len(SHARE_CLASSES)), labels=SHARE_LABELS)
        recovered = np.mean(np.array(mine["outcome"].to_pylist()) == "hover")
        figure.suptitle(f"{design} design: recovery over the envelope ({mine.num_rows} flights, {recovered:.1%} reach hover)")
        path = directory / f"roa_{design}.png"
        figure.savefig(path, dpi=90)
        plt.close(figure)
        written.append(path)

    figure, axis = plt.subplots(figsize=(7, 3.5), layout="constrained")
    latest = float(np.nanmax(table["time_to_hover"].to_numpy(zero_copy_only=False), initial=0.0))
    for design in designs:
        times = table.filter(pc.equal(table["design"], design))["time_to_hover"].drop_null().to_numpy()
        axis.hist(times, bins=np.linspace(0.0, max(latest, 1.0), 61), histtype="step", linewidth=1.5,
                  label=f"{design} ({len(times)} reach hover)")
    axis.set_xlabel("time to hover [s]")
    axis.set_ylabel("flights")
    axis.legend()
    axis.grid(True, alpha=0.3)
    path = directory / "time_to_hover.png"
    figure.savefig(path, dpi=90)
    plt.close(figure)
    written.append(path)
    return written
