"""A flown trajectory: what the closed loop records at every controller sample."""

from __future__ import annotations

import dataclasses

import numpy as np

MEASUREMENT_NAMES = ("u", "v", "w", "p", "q", "r", "psi")  # what the controller sees (docs/model.md 11)


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """One flight, sampled at the controller's rate (row k is time k * 20 ms).

    `state` is the plant's true state (layout `mjheli.state.STATE_NAMES`); `commanded` the
    controller's output before saturation and `applied` what the plant received (held for the
    next sample period); `estimate` the Kalman predictor's state estimate, named by
    `estimate_names`; `measurement` the outputs of `MEASUREMENT_NAMES`.
    """

    time: np.ndarray  # (N,) s
    state: np.ndarray  # (N, 16)
    commanded: np.ndarray  # (N, 4) u_lat, u_long, u_col, u_ped
    applied: np.ndarray  # (N, 4)
    estimate: np.ndarray  # (N, len(estimate_names))
    estimate_names: tuple[str, ...]
    measurement: np.ndarray  # (N, 7)
    plant: str  # "mujoco" or "reference"
    design: str  # "paper" or "derived"
    scenario: int | None = None  # Table 11.5 case, None for a custom start
