"""NASA TM-2015-218675 check-case 2 (tumbling brick), read from tests/data (see its README)."""

from __future__ import annotations

import csv
import functools
from pathlib import Path

import numpy as np
import pytest

FOLDER = Path(__file__).parent / "data" / "nasa-tm-2015-218675-atmos02"
FILES = ("Atmos_02_sim_01.csv", "Atmos_02_sim_04.csv")
RATE_COLUMNS = tuple(f"bodyAngularRateWrtEi_deg_s_{axis}" for axis in ("Roll", "Pitch", "Yaw"))


@functools.cache
def read_rates() -> dict[str, np.ndarray]:
    """{file: rows of (time, roll, pitch, yaw rate in deg/s)}; a missing file fails the test."""
    tables = {}
    for name in FILES:
        path = FOLDER / name
        if not path.is_file():
            pytest.fail(f"NASA check-case data not found: {path}")
        with path.open(newline="") as handle:
            rows = list(csv.DictReader(handle))
        tables[name] = np.array([[float(row["time"])] + [float(row[c]) for c in RATE_COLUMNS] for row in rows])
    return tables
