"""Batches of closed-loop flights: N starts, each with its own parameters and design, all cores.

    result = fly_batch(starts, duration=30.0, design="derived")      # starts: (N, N_STATES)
    result.outcome            # per flight: "hover", "never", "diverged", "ground", "rotor", "singular"
    result.time_to_hover      # s, NaN where the flight did not end in hover

On the reference model the batch is one compiled, parallel loop (`mjheli.flights.closed_loop`); on
the MuJoCo plant (`plant="mujoco"`) every 20 ms sample steps all flights with
`mujoco.rollout` and the native callback, the controller compiled in between. One failing
flight never stops the others.

The plants fly in free air; with `height` a flight that comes down to the ground is judged
`ground` at the first sample where its skids' lowest point is at or below it
(`mjheli.control.phases.skid_height`, where the mission loop judges it too). The kernels do not
know the ground: a flight whose largest |z| comes within the skids' reach (`SKID_REACH`) of
`height` is flown again singly (the same kernels, as `record` does) and its samples are searched
for the first one with the skids at or below the ground.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from mjheli.conditions.flight_conditions import Conditions
from mjheli.control.controller import SAMPLE_TIME, HoverController
from mjheli.control.design import ControllerDesign, make_design
from mjheli.control.phases import skid_height
from mjheli.errors import InputError, MjheliError
from mjheli.flights.closed_loop import FINAL, LARGEST, OUTCOME_WIDTH, SATURATION, fly_batch_kernel, stack_designs
from mjheli.flights.flight import checked_duration, fly, saturation_share
from mjheli.flights.mission import check_above_ground, descent_speed
from mjheli.flights.mujoco_batch import mujoco_batch
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.compiled import EULER_SINGULAR, NOT_FINITE, OK, ROTOR_DID_NOT_CONVERGE
from mjheli.physics.params import R50, Params
from mjheli.physics.state import EULER, POSITION, Z, checked_state, checked_timestep
from mjheli.plants.ground import SKID_ENDS, SKID_RADIUS
from mjheli.plants.reference import MAX_EULER_TURN_PER_STEP
from mjheli.plants.registry import make_plant

# The farthest the skids' lowest point lies below the COG at any attitude [m]: the end sphere
# farthest from the COG, plus its radius (models/r50.xml, `mjheli.plants.ground`).
SKID_REACH = float(np.linalg.norm(SKID_ENDS, axis=1).max()) + SKID_RADIUS
OUTCOMES = {OK: "never", NOT_FINITE: "diverged", ROTOR_DID_NOT_CONVERGE: "rotor", EULER_SINGULAR: "singular"}
REASONS = {
    "hover": "reached hover and stayed until the end",
    "never": "flew to the end without settling in the hover box",
    "diverged": "the state stopped being finite",
    "ground": "came down to the ground",  # a skid reached it
    "rotor": "the rotor model met an impossible state",
    "singular": "the reference model met the 3-2-1 Euler singularity",
    "controller": "the controller failed: it raised, or gave no four finite inputs",  # one of one's own
}


@dataclasses.dataclass(frozen=True)
class BatchResult:
    """Per-flight results of `fly_batch`, each array's first axis the flight."""

    outcome: tuple[str, ...]  # a key of REASONS
    time_to_hover: np.ndarray  # (N,) s, NaN where none
    failed_at: np.ndarray  # (N,) s, the sample time a failed flight stopped at (a `ground` flight: met the ground); NaN if it did not
    impact_speed: np.ndarray  # (N,) m/s, a `ground` flight's descent speed at that sample; NaN for the others
    largest: np.ndarray  # (N, N_STATES) largest |state| reached
    saturation: np.ndarray  # (N, 4) share of samples with each input clipped
    final: np.ndarray  # (N, N_STATES) last state
    trajectories: dict[int, Trajectory]  # the flights asked for with `record`, up to where each ended
    mujoco_warnings: tuple[str, ...] = ()  # what MuJoCo said during a MuJoCo batch (about failed flights)
    touchdown: np.ndarray | None = None  # (N, 8) flights flown with a take-off and landing: `mjheli.flights.touchdown.Touchdown`'s figures
    fault_events: tuple[tuple, ...] | None = None  # flights flown with sensor faults: each one's FaultEvents, up to where it ended

    def __len__(self) -> int:
        return len(self.outcome)


def _each(value, count: int, single: tuple[type, ...]) -> list:
    """`value` for every flight: one given for all, or a sequence of one per flight."""
    values = [value] * count if isinstance(value, single) else list(value)
    if len(values) != count:
        raise InputError(f"need one per flight or one for all: got {len(values)} for {count} flights")
    return values


def _recorded(record, count: int) -> list[int]:
    """The flights `record` asks for, each a whole number from 0 to count - 1."""
    if isinstance(record, (str, bytes)) or not isinstance(record, (Sequence, np.ndarray)):
        raise InputError(f"record must be a sequence of flight numbers, e.g. [0, 3], got {record!r}")
    wrong = [index for index in record
             if isinstance(index, (bool, np.bool_)) or not isinstance(index, (int, np.integer)) or not 0 <= index < count]
    if wrong:
        raise InputError(f"record asks for flight(s) {', '.join(map(repr, wrong))}, but the batch's flights are 0 to {count - 1}")
    return [int(index) for index in record]


def fly_batch(
    starts,
    duration: float = 30.0,
    design: str | ControllerDesign | Sequence[str | ControllerDesign] = "derived",
    params: Params | Sequence[Params] = R50,
    *,
    plant: str = "reference",
    record: Sequence[int] = (),
    timestep: float = 0.001,
    height: float | None = None,
) -> BatchResult:
    """Fly N closed-loop flights from `starts` (N, N_STATES) for `duration` s each.

    `params` and `design` are one for all or one per flight; a design named by a string is
    made for each distinct parameter set. `record` lists flights whose `Trajectory` is kept too
    (flown again singly, the same kernels), up to where each ended: a failed flight to its last
    good sample, a `ground` flight to the ground; a flight that failed in its first step has
    none. `height` [m]: the ground lies that far below z = 0 (NED, z down), and a flight whose
    skids reach it at a sample is `ground` there; None: free air, no ground.
    """
    starts = np.array([checked_state(start) for start in np.atleast_2d(starts)])
    count = len(starts)
    if count == 0:
        raise InputError("starts holds no flight: give one start (N_STATES,) or several (N, N_STATES)")
    record = _recorded(record, count)
    n_rows = round(checked_duration(duration) / SAMPLE_TIME) + 1
    timestep = checked_timestep(timestep)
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

    if height is not None:
        height = Conditions(height=height).height  # a positive, finite number
        for index, start in enumerate(starts):
            try:
                check_above_ground(start, height)  # as the mission loop checks its start
            except InputError as error:
                raise InputError(f"flight {index}: {error}") from None

    messages: list[str] = []
    if plant == "reference":
        table = _reference_batch(starts, parameter_sets, flight_designs, n_rows, n_steps, timestep)
    elif plant == "mujoco":
        table, messages = mujoco_batch(starts, parameter_sets, flight_designs, n_rows, n_steps, timestep)
    else:
        raise InputError(f"plant must be 'reference' or 'mujoco', got {plant!r}")

    status, failed_row, hover = table[:, 0].astype(int), table[:, 1], table[:, 2]
    outcome = ["hover" if s == OK and h >= 0.0 else OUTCOMES[s] for s, h in zip(status, hover)]
    time_to_hover = np.where(hover >= 0.0, hover, np.nan)
    failed_at = np.where(status != OK, failed_row * SAMPLE_TIME, np.nan)
    impact_speed = np.full(count, np.nan)
    largest, saturation, final = (table[:, LARGEST:SATURATION].copy(), table[:, SATURATION:FINAL].copy(),
                                  table[:, FINAL:OUTCOME_WIDTH].copy())
    samples = np.where(status == OK, n_rows - 1, failed_row).astype(int)  # flown after the start
    # the skids within reach of the ground at some sample, or the COG as high above z = 0
    reaching = [] if height is None else np.flatnonzero(largest[:, Z] >= height - SKID_REACH).tolist()
    trajectories = {}
    for index in sorted({*record, *reaching}):
        ground = height if index in reaching else None
        trajectory = _flown_again(plant, parameter_sets[index], flight_designs[index], starts[index], samples[index], timestep,
                                  ground)
        if trajectory is None:
            continue
        strike = None if height is None else _ground_strike(trajectory, height)
        if strike is not None:  # the flight ends there: its summary is of the samples up to the ground
            trajectory = _until(trajectory, strike)
            outcome[index], time_to_hover[index], failed_at[index] = "ground", np.nan, trajectory.time[-1]
            impact_speed[index] = descent_speed(trajectory.state[-1])
            largest[index], final[index] = np.abs(trajectory.state).max(axis=0), trajectory.state[-1]
            saturation[index] = list(saturation_share(trajectory).values())
        if index in record:
            trajectories[index] = trajectory
    return BatchResult(
        outcome=tuple(outcome), time_to_hover=time_to_hover, failed_at=failed_at, impact_speed=impact_speed,
        largest=largest, saturation=saturation, final=final, trajectories=trajectories, mujoco_warnings=tuple(messages),
    )


def _flown_again(plant: str, params: Params, design: ControllerDesign, start: np.ndarray, samples: int, timestep: float,
                 height: float | None = None) -> Trajectory | None:
    """A batch's flight flown again singly on the batch's plant for its first `samples` samples, the
    ones the batch flew without failing; None where there are none. Looking for the ground
    (`height`), it is flown for 1 s, 2 s, 4 s, ... until a sample at or below the ground is in it
    or it is whole: most strikes come early, and a single MuJoCo flight is slow. A MuJoCo flight
    flown again steps by `mj_step` instead of `mujoco.rollout`, the same physics to rounding, and
    stops at MuJoCo's first warning: one that fails sooner so is kept up to its last sample."""
    if samples < 1:
        return None
    for length in [samples] if height is None else _looks(samples):
        flown = make_plant(plant, params, timestep)
        try:
            trajectory = fly(flown, HoverController(design), start, length * SAMPLE_TIME)
        except MjheliError:  # it stopped within the sample it was in: fly the ones before (fewer, so this ends)
            before = math.ceil(flown.time / SAMPLE_TIME - 1e-9) - 1
            return _flown_again(plant, params, design, start, min(before, length - 1), timestep)
        if height is not None and _ground_strike(trajectory, height) is not None:
            break
    return trajectory


def _looks(samples: int) -> list[int]:
    """The samples flown in each look for the ground: 1 s, then twice as long each time, the last the whole flight."""
    lengths = [round(1.0 / SAMPLE_TIME)]
    while lengths[-1] < samples:
        lengths.append(2 * lengths[-1])
    return [*lengths[:-1], samples]


def _ground_strike(trajectory: Trajectory, height: float) -> int | None:
    """The first sample at which the flight's skids are at or below the ground `height` below z = 0
    (`skid_height`, as the mission loop judges it); None if they never are."""
    near = np.flatnonzero(trajectory.state[:, Z] >= height - SKID_REACH)  # the others cannot reach it
    return next((int(row) for row in near if skid_height(height, trajectory.state[row, POSITION],
                                                         *trajectory.state[row, EULER][:2]) <= 0.0), None)


_PER_SAMPLE = ("time", "state", "commanded", "applied", "estimate", "measurement")  # a Trajectory's arrays of one row per sample


def _until(trajectory: Trajectory, row: int) -> Trajectory:
    """`trajectory`'s samples 0 to `row`."""
    return dataclasses.replace(trajectory, **{name: getattr(trajectory, name)[: row + 1] for name in _PER_SAMPLE})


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

