"""Reading a recording back for the tests, with rerun-sdk's own reader."""

from __future__ import annotations

import collections

import numpy as np
from rerun.chunk import RrdReader

from mjheli.recording.flight_recording import TIMELINE


def read_columns(path) -> dict[tuple[str, str], tuple[np.ndarray | None, list]]:
    """{(entity, component): (sim_time in ns or None when static, values per row)} of a .rrd file."""
    rows = collections.defaultdict(list)
    for chunk in RrdReader(path).store().stream():
        batch = chunk.to_record_batch()
        times = batch.column(TIMELINE).cast("int64").to_numpy() if TIMELINE in batch.column_names else None
        for name in batch.column_names:
            if name != TIMELINE and not name.startswith("rerun.controls"):
                rows[(chunk.entity_path, name)].append((times, batch.column(name).to_pylist()))
    columns = {}
    for key, parts in rows.items():
        values = [value for _, vs in parts for value in vs]
        if parts[0][0] is None:
            columns[key] = (None, values)
        else:
            times = np.concatenate([t for t, _ in parts])
            order = np.argsort(times, kind="stable")
            columns[key] = (times[order], [values[i] for i in order])
    return columns


def series(columns, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time in ns, values) of the Scalars entity `entity` of `read_columns`."""
    times, values = columns[(f"/{entity}", "Scalars:scalars")]
    return times, np.array(values)
