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


def read_views(path) -> list[dict]:
    """The views of a .rrd file's blueprint: {"kind", "name", "origin", "query"} each, plus "eye"
    ({component: value}) for a 3D view's eye controls and "grid" (the same) for its line grid, None where not set."""
    reader = RrdReader(path)
    fields, eyes, grids = collections.defaultdict(dict), {}, {}
    for chunk in reader.store(store=reader.blueprints()[0]).stream():
        batch = chunk.to_record_batch()
        view, _, part = chunk.entity_path.removeprefix("/view/").partition("/")
        if not chunk.entity_path.startswith("/view/"):
            continue
        for name in batch.column_names:
            if ":" not in name:  # the blueprint's timelines
                continue
            values = batch.column(name).to_pylist()
            if part in ("EyeControls3D", "LineGrid3D"):
                (eyes if part == "EyeControls3D" else grids).setdefault(view, {})[name.split(":")[-1]] = values[-1][0]
            elif name.split(":")[-1] in ("class_identifier", "display_name", "space_origin", "query"):
                fields[view][name.split(":")[-1]] = values[-1]
    return [{"kind": f["class_identifier"][0], "name": f.get("display_name", [None])[0], "origin": f["space_origin"][0],
             "query": fields[view].get("query", []), "eye": eyes.get(view), "grid": grids.get(view)}
            for view, f in fields.items() if "class_identifier" in f]
