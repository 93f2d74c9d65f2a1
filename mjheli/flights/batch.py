"""Batches of closed-loop flights: N starts, each with its own parameters and design, all cores.

    result = fly_batch(starts, duration=30.0, design="derived")      # starts: (N, N_STATES)
    result.outcome            # per flight: "hover", "never", "diverged", "rotor", "singular"
    result.time_to_hover      # s, NaN where the flight did not end in hover

On the reference model the batch is one compiled, parallel loop (`mjheli.flights.closed_loop`); on
the MuJoCo plant (`plant="mujoco"`) every 20 ms sample steps all flights with
`mujoco.rollout` and the native callback, the controller compiled in between. One failing
flight never stops the others.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from mjheli.control.controller import SAMPLE_TIME, HoverController
from mjheli.control.design import ControllerDesign, make_design
from mjheli.errors import InputError
from mjheli.flights.closed_loop import FINAL, LARGEST, OUTCOME_WIDTH, SATURATION, fly_batch_kernel, stack_designs
from mjheli.flights.flight import checked_duration, fly
from mjheli.flights.mujoco_batch import mujoco_batch
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.compiled import EULER_SINGULAR, NOT_FINITE, OK, ROTOR_DID_NOT_CONVERGE
from mjheli.physics.params import R50, Params
from mjheli.physics.state import checked_state
from mjheli.plants.reference import MAX_EULER_TURN_PER_STEP
from mjheli.plants.registry import make_plant

OUTCOMES = {OK: "never", NOT_FINITE: "diverged", ROTOR_DID_NOT_CONVERGE: "rotor", EULER_SINGULAR: "singular"}
REASONS = {
    "hover": "reached hover and stayed until the end",
    "never": "flew to the end without settling in the hover box",
    "diverged": "the state stopped being finite",
    "rotor": "the rotor model met an impossible state",
    "singular": "the reference model met the 3-2-1 Euler singularity",
}


@dataclasses.dataclass(frozen=True)
class BatchResult:
    """Per-flight results of `fly_batch`, each array's first axis the flight."""

    outcome: tuple[str, ...]  # a key of REASONS
    time_to_hover: np.ndarray  # (N,) s, NaN where none
    failed_at: np.ndarray  # (N,) s, the sample time a failed flight stopped at; NaN if it did not
    largest: np.ndarray  # (N, N_STATES) largest |state| reached
    saturation: np.ndarray  # (N, 4) share of samples with each input clipped
    final: np.ndarray  # (N, N_STATES) last state
    trajectories: dict[int, Trajectory]  # the full flights asked for with `record`
    mujoco_warnings: tuple[str, ...] = ()  # what MuJoCo said during a MuJoCo batch (about failed flights)

    def __len__(self) -> int:
        return len(self.outcome)


def _each(value, count: int, single: tuple[type, ...]) -> list:
    """`value` for every flight: one given for all, or a sequence of one per flight."""
    values = [value] * count if isinstance(value, single) else list(value)
    if len(values) != count:
        raise InputError(f"need one per flight or one for all: got {len(values)} for {count} flights")
    return values


def fly_batch(
    starts,
    duration: float = 30.0,
    design: str | ControllerDesign | Sequence[str | ControllerDesign] = "derived",
    params: Params | Sequence[Params] = R50,
    *,
    plant: str = "reference",
    record: Sequence[int] = (),
    timestep: float = 0.001,
) -> BatchResult:
    """Fly N closed-loop flights from `starts` (N, N_STATES) for `duration` s each.

    `params` and `design` are one for all or one per flight; a design named by a string is
    made for each distinct parameter set. `record` lists flights whose whole `Trajectory` is
    kept too (flown again singly, the same kernels).
    """
    starts = np.array([checked_state(start) for start in np.atleast_2d(starts)])
    count = len(starts)
    n_rows = round(checked_duration(duration) / SAMPLE_TIME) + 1
    n_steps = round(SAMPLE_TIME / timestep)
    if abs(n_steps * timestep - SAMPLE_TIME) > 1e-12:
        raise InputError(f"timestep {timestep} s does not divide the {SAMPLE_TIME} s sample time")
    parameter_sets = _each(params, count, (Params,))
    named: dict[tuple[str, int], ControllerDesign] = {}  # a named design, made once per parameter set
    flight_designs = []
    for item, p in zip(_each(design, count, (str, ControllerDesign)), parameter_sets):
        if isinstance(item, str):
            if (item, id(p)) not in named:
                named[item, id(p)] = make_design(item, p)
            item = named[item, id(p)]
        flight_designs.append(item)
    for p, d in zip(parameter_sets, flight_designs):
        if not np.array_equal(d.input_limits, p.input_limits):
            raise InputError("a flight's design saturates at other limits than its parameter file's actuators")

    messages: list[str] = []
    if plant == "reference":
        table = _reference_batch(starts, parameter_sets, flight_designs, n_rows, n_steps, timestep)
    elif plant == "mujoco":
        table, messages = mujoco_batch(starts, parameter_sets, flight_designs, n_rows, n_steps, timestep)
    else:
        raise InputError(f"plant must be 'reference' or 'mujoco', got {plant!r}")

    status, failed_row, hover = table[:, 0].astype(int), table[:, 1], table[:, 2]
    outcome = tuple("hover" if s == OK and h >= 0.0 else OUTCOMES[s] for s, h in zip(status, hover))
    trajectories = {}
    for index in record:  # flown again on the batch's own plant
        flown = make_plant(plant, parameter_sets[index], timestep)
        trajectories[index] = fly(flown, HoverController(flight_designs[index]), starts[index], duration)
    return BatchResult(
        outcome=outcome,
        time_to_hover=np.where(hover >= 0.0, hover, np.nan),
        failed_at=np.where(status != OK, failed_row * SAMPLE_TIME, np.nan),
        largest=table[:, LARGEST:SATURATION].copy(),
        saturation=table[:, SATURATION:FINAL].copy(),
        final=table[:, FINAL:OUTCOME_WIDTH].copy(),
        trajectories=trajectories,
        mujoco_warnings=tuple(messages),
    )


def _reference_batch(starts, parameter_sets, flight_designs, n_rows, n_steps, timestep) -> np.ndarray:
    unique = list({id(d): d for d in flight_designs}.values())
    index = {id(d): i for i, d in enumerate(unique)}
    shapes = {d.arrays.Phi.shape for d in unique}
    if len(shapes) > 1:  # a batch's designs must share a state set (one compiled type)
        raise InputError(f"designs in one batch must have the same number of states, got {sorted(shapes)}")
    outcome = np.zeros((len(starts), OUTCOME_WIDTH))
    fly_batch_kernel(
        np.array([p.vector for p in parameter_sets]), True, stack_designs(unique),
        np.array([index[id(d)] for d in flight_designs], dtype=np.int64), starts, n_rows, n_steps, timestep,
        MAX_EULER_TURN_PER_STEP, SAMPLE_TIME, outcome,
    )
    return outcome

