"""Closed-loop flights: a plant, the hover controller, the report's test cases (Table 11.5).

Physics runs at the plant's own step (1 ms); the controller samples the true state's measured
outputs every 20 ms and its saturated command is held for the next 20 ms (zero-order hold).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable

import numpy as np

from .controller import SAMPLE_TIME, HoverController
from .frames import EulerSingularityError
from .params import R50, Params
from .plant import MujocoPlant
from .reference import ReferenceModel
from .rotor import RotorConvergenceError
from .state import EULER, INPUT_NAMES, RATES, STATE_NAMES, VELOCITY, NonFiniteError
from .trajectory import MEASUREMENT_NAMES, Trajectory
from .trim import trim

HOVER_ANGLE = 0.1  # rad, every |Euler angle| below this ... (Table 11.5)
HOVER_SPEED = 0.5  # m/s, ... and every |body velocity| below this: "in hover"

_MEASURED = [STATE_NAMES.index(name) for name in MEASUREMENT_NAMES]
_UNITS = {"u": "m/s", "v": "m/s", "w": "m/s", "phi": "rad", "theta": "rad", "psi": "rad", "p": "rad/s", "q": "rad/s", "r": "rad/s"}


def _value_text(value: float, unit: str) -> str:
    for denominator in (1, 2, 4):
        if math.isclose(value, math.pi / denominator):
            return "pi" if denominator == 1 else f"pi/{denominator}"
    return f"{value:g} {unit}"


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One test case of Table 11.5: hover trim plus `offsets` (names of STATE_NAMES)."""

    case: int
    offsets: dict[str, float]
    report_time_s: float  # the report's time to hover

    @property
    def description(self) -> str:
        """The offsets as the report writes them, e.g. "u = v = w = 3 m/s, phi = theta = psi = pi/4"."""
        groups: dict[tuple[float, str], list[str]] = {}
        for name, value in self.offsets.items():
            groups.setdefault((value, _UNITS.get(name, "")), []).append(name)
        return ", ".join(" = ".join(names) + " = " + _value_text(value, unit) for (value, unit), names in groups.items())


_VELOCITIES = ("u", "v", "w")
_ANGLES = ("phi", "theta", "psi")
SCENARIOS: dict[int, Scenario] = {
    s.case: s
    for s in (
        Scenario(1, {"u": 14.0}, 16.0),
        Scenario(2, {"v": 8.0}, 9.0),
        Scenario(3, {"w": 60.0}, 2.0),
        Scenario(4, {"phi": math.pi / 2}, 14.0),
        Scenario(5, {"theta": math.pi / 2}, 18.0),
        Scenario(6, {"psi": math.pi / 2}, 10.0),
        Scenario(7, dict.fromkeys(_VELOCITIES, 3.0), 10.0),
        Scenario(8, dict.fromkeys(_ANGLES, math.pi / 4), 14.0),
        Scenario(9, {**dict.fromkeys(_VELOCITIES, 3.0), **dict.fromkeys(_ANGLES, math.pi / 4)}, 16.0),
        Scenario(10, {**dict.fromkeys(_VELOCITIES, 0.2), **dict.fromkeys(_ANGLES, 0.2)}, 10.0),
    )
}


class ReplayDivergedError(RuntimeError):
    """An open-loop replay drifted away from the trajectory it replays."""


def initial_state(offsets: dict[str, float], params: Params = R50) -> np.ndarray:
    """The hover trim state (16,) with `offsets` added to the named entries."""
    state = trim(params).state
    for name, value in offsets.items():
        if name not in STATE_NAMES:
            raise ValueError(f"unknown state name {name!r}; expected one of {STATE_NAMES}")
        state[STATE_NAMES.index(name)] += value
    return state


def make_plant(name: str, params: Params = R50, timestep: float = 0.001):
    """"mujoco" -> mjheli.plant.MujocoPlant, "reference" -> mjheli.ReferenceModel."""
    if name == "reference":
        return ReferenceModel(params, timestep)
    if name == "mujoco":
        return MujocoPlant(params, timestep)
    raise ValueError(f"plant must be 'mujoco' or 'reference', got {name!r}")


def plant_name(plant) -> str:
    return "reference" if isinstance(plant, ReferenceModel) else "mujoco"


def _steps_per_sample(plant) -> int:
    steps = SAMPLE_TIME / plant.timestep
    if abs(steps - round(steps)) > 1e-9:
        raise ValueError(f"plant timestep {plant.timestep} s does not divide the {SAMPLE_TIME} s sample time")
    return round(steps)


def fly(plant, controller: HoverController, initial_state, duration: float = 30.0, scenario: int | None = None) -> Trajectory:
    """Closed-loop flight from `initial_state` for `duration` s; rows at t = 0, 20 ms, ..., duration.

    Each sample: measure (u, v, w, p, q, r, psi) from the true state, command, saturate, then
    hold the applied input over the next 20 ms of plant steps. The last row's command is not
    flown. Plant errors (EulerSingularityError, NonFiniteError) propagate.
    """
    if not (math.isfinite(duration) and duration >= SAMPLE_TIME):
        raise ValueError(f"duration must be finite and at least one {SAMPLE_TIME} s sample, got {duration!r}")
    n_steps = _steps_per_sample(plant)
    n_rows = round(duration / SAMPLE_TIME) + 1  # whole samples: the flight ends at the nearest one
    plant.reset(initial_state)
    controller.reset()
    states, commanded, applied, estimates = [], [], [], []
    for row in range(n_rows):
        state = plant.state
        command = controller.update(state[_MEASURED])
        held = controller.saturate(command)
        states.append(state), commanded.append(command), applied.append(held), estimates.append(controller.estimate)
        if row < n_rows - 1:
            plant.step(held, n=n_steps)
    states = np.array(states)
    return Trajectory(
        time=np.arange(n_rows) * SAMPLE_TIME, state=states, commanded=np.array(commanded),
        applied=np.array(applied), estimate=np.array(estimates), estimate_names=controller.estimate_names,
        measurement=states[:, _MEASURED], plant=plant_name(plant), design=controller.design, scenario=scenario,
    )  # fmt: skip


def _angle_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a - b + np.pi) % (2.0 * np.pi) - np.pi


def state_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a - b for (..., 16) states, Euler angles the short way round (plants may wrap psi)."""
    difference = np.asarray(a) - np.asarray(b)
    difference[..., EULER] = _angle_difference(np.asarray(a)[..., EULER], np.asarray(b)[..., EULER])
    return difference


def replay(plant, trajectory: Trajectory, max_deviation: float = 1.0) -> np.ndarray:
    """Fly `plant` open loop with `trajectory.applied` from `trajectory.state[0]`: (N, 16) states
    at the trajectory's sample times.

    The helicopter is open-loop unstable, so small plant differences grow; once any velocity
    [m/s], Euler angle [rad] or rate [rad/s] differs from the recorded one by more than
    `max_deviation`, this raises ReplayDivergedError naming the time rather than return a
    trajectory that no longer describes the same flight.
    """
    n_steps = _steps_per_sample(plant)
    plant.reset(trajectory.state[0])
    states = [plant.state]
    compared = np.r_[np.arange(16)[VELOCITY], np.arange(16)[EULER], np.arange(16)[RATES]]
    for row in range(1, len(trajectory.time)):
        try:
            states.append(plant.step(trajectory.applied[row - 1], n=n_steps))
        except (NonFiniteError, EulerSingularityError, RotorConvergenceError) as error:
            raise ReplayDivergedError(f"replay on the {plant_name(plant)} plant failed at t = {trajectory.time[row]:.2f} s: {error}") from error
        worst = np.abs(state_difference(states[-1], trajectory.state[row])[compared])
        if worst.max() > max_deviation:
            name = STATE_NAMES[compared[int(np.argmax(worst))]]
            raise ReplayDivergedError(
                f"replay on the {plant_name(plant)} plant diverged at t = {trajectory.time[row]:.2f} s: "
                f"{name} differs by {worst.max():.3g} (limit {max_deviation})"
            )
    return np.array(states)


def largest_velocity_difference(states: np.ndarray, other: np.ndarray) -> float:
    """max |body velocity difference| [m/s] between two (N, 16) state histories."""
    return float(np.abs(states[:, VELOCITY] - other[:, VELOCITY]).max())


def in_hover(states: np.ndarray) -> np.ndarray:
    """Per row: every |Euler angle| < 0.1 rad and every |body velocity| < 0.5 m/s (Table 11.5)."""
    angles = _angle_difference(states[:, EULER], 0.0)
    return (np.abs(angles) < HOVER_ANGLE).all(axis=1) & (np.abs(states[:, VELOCITY]) < HOVER_SPEED).all(axis=1)


def time_to_hover(trajectory: Trajectory) -> float | None:
    """The report's metric: the earliest time from which to the end the helicopter stays in
    hover (`in_hover`: phi, theta, psi and u, v, w); None if it is not in hover at the end."""
    hovering = in_hover(trajectory.state)
    if not hovering[-1]:
        return None
    outside = np.flatnonzero(~hovering)
    return float(trajectory.time[outside[-1] + 1]) if outside.size else float(trajectory.time[0])


def saturation_share(trajectory: Trajectory) -> dict[str, float]:
    """Per input, the fraction of samples in which the command was clipped (Table 9.1)."""
    clipped = trajectory.applied != trajectory.commanded
    return {name: float(share) for name, share in zip(INPUT_NAMES, clipped.mean(axis=0))}


def run_scenarios(
    cases: Iterable[int] = range(1, 11),
    plants: Iterable[str] = ("mujoco", "reference"),
    designs: Iterable[str] = ("derived",),
    duration: float = 30.0,
    progress: Callable[[int, int, str], None] | None = None,
    params: Params = R50,
) -> list[dict]:
    """Fly every case x plant x design of Table 11.5; one record per flight.

    Keys: case, plant, design, initial_offset, time_to_hover_s (None if not in hover at the
    end), report_time_s, peak_saturation ({input: fraction of samples clipped}),
    max_velocity_difference_m_s (largest |body velocity| difference between the mujoco and the
    reference flights of the same case and design; None unless both flew), error (None, or
    why the flight could not be flown, e.g. the reference model at theta = pi/2).
    """
    cases, plants, designs = list(cases), list(plants), list(designs)
    controllers = {design: HoverController(design, params) for design in designs}
    plant_objects = {name: make_plant(name, params) for name in plants}
    total = len(cases) * len(plants) * len(designs)
    records, flown = [], {}
    for case in cases:
        scenario = SCENARIOS[case]
        start = initial_state(scenario.offsets, params)
        for design in designs:
            for name in plants:
                record = dict(
                    case=case, plant=name, design=design, initial_offset=scenario.description,
                    time_to_hover_s=None, report_time_s=scenario.report_time_s, peak_saturation=None,
                    max_velocity_difference_m_s=None, error=None,
                )  # fmt: skip
                try:
                    trajectory = fly(plant_objects[name], controllers[design], start, duration, scenario=case)
                except EulerSingularityError as error:
                    record["error"] = f"{name} model cannot fly from {scenario.description} (Euler singularity): {error}"
                except (NonFiniteError, RotorConvergenceError) as error:
                    record["error"] = f"{name} flight failed: {error}"
                else:
                    record["time_to_hover_s"] = time_to_hover(trajectory)
                    record["peak_saturation"] = saturation_share(trajectory)
                    flown[case, design, name] = trajectory
                records.append(record)
                if progress is not None:
                    progress(len(records), total, f"case {case} {name} {design}")
            if (case, design, "mujoco") in flown and (case, design, "reference") in flown:
                difference = largest_velocity_difference(flown[case, design, "mujoco"].state, flown[case, design, "reference"].state)
                for record in records[-len(plants) :]:
                    record["max_velocity_difference_m_s"] = difference
    return records


def format_table(records: list[dict]) -> str:
    """A text table of `run_scenarios` records: time to hover vs the report, saturation shares
    [% of samples] per input and, where both plants flew, the largest mujoco/reference
    difference in body velocity."""
    with_difference = any(r["max_velocity_difference_m_s"] is not None for r in records)
    header = ["case", "initial offset", "plant", "design", "hover [s]", "report [s]", *(f"sat {n} %" for n in INPUT_NAMES)]
    if with_difference:
        header.append("max |dv| [m/s]")
    rows = [header]
    notes = []
    for r in records:
        saturation = r["peak_saturation"]
        row = [
            str(r["case"]), r["initial_offset"], r["plant"], r["design"],
            "-" if r["time_to_hover_s"] is None else f"{r['time_to_hover_s']:.2f}", f"{r['report_time_s']:g}",
            *(("-" if saturation is None else f"{100 * saturation[n]:.1f}") for n in INPUT_NAMES),
        ]  # fmt: skip
        if with_difference:
            difference = r["max_velocity_difference_m_s"]
            row.append("-" if difference is None else f"{difference:.2e}")
        rows.append(row)
        if r["error"]:
            notes.append(f"case {r['case']} {r['plant']} {r['design']}: {r['error']}")
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * width for width in widths))
    return "\n".join(lines + notes)
