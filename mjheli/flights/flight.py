"""Closed-loop flights: a plant, the hover controller, an open-loop replay, the hover metrics.

Physics runs at the plant's own step (1 ms); the controller samples the true state's measured
outputs every 20 ms and its saturated command is held for the next 20 ms (zero-order hold).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from mjheli.conditions.flight_conditions import ServoBank
from mjheli.control.controller import SAMPLE_TIME, HoverController
from mjheli.control.guidance import MAP_SIZE
from mjheli.control.interface import OBSERVATION_NAMES, checked_controller, command_of, controller_name
from mjheli.control.trim import trim
from mjheli.errors import InputError, MjheliError, ReplayDivergedError
from mjheli.flights.closed_loop import HOVER_ANGLE, HOVER_SPEED, MEASURED, fly_reference
from mjheli.flights.scenarios import SCENARIOS
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.params import R50, Params
from mjheli.physics.state import EULER, INPUT_NAMES, N_STATES, RATES, STATE_NAMES, VELOCITY, checked_number
from mjheli.plants.reference import MAX_EULER_TURN_PER_STEP, ReferenceModel
from mjheli.plants.registry import PLANTS, Plant, make_plant

__all__ = [
    "MAX_DURATION",
    "OFFSET_KINDS",
    "OFFSET_LIMITS",
    "SCENARIOS",
    "checked_duration",
    "checked_offset",
    "fly",
    "fly_controller",
    "in_hover",
    "initial_state",
    "largest_velocity_difference",
    "make_plant",
    "replay",
    "saturation_share",
    "state_difference",
    "time_to_hover",
]


MAX_DURATION = 3600.0  # s, the longest flight: beyond an hour a duration is a slip (1e9 s would fly for weeks)
# The largest offset from hover a start may take, per kind of state, (limit, unit): beyond these a
# start describes no flight of this helicopter. Table 11.5 goes as far as w = 60 m/s and pi/2.
OFFSET_KINDS: dict[tuple[str, ...], tuple[float, str]] = {
    ("x", "y", "z"): (MAP_SIZE, "m"),  # the map of mjheli.control.guidance
    ("u", "v", "w"): (100.0, "m/s"),
    ("phi", "theta", "psi"): (math.pi, "rad"),
    ("p", "q", "r"): (2.0 * math.pi, "rad/s"),  # a turn a second
    ("beta_CR1s", "beta_CR1c", "beta_1s", "beta_1c", "r_fb"): (math.pi / 2.0, "rad"),  # a blade standing upright
    ("beta_CR1s_dot", "beta_CR1c_dot"): (100.0, "rad/s"),
}
OFFSET_LIMITS: dict[str, tuple[float, str]] = {name: kind for names, kind in OFFSET_KINDS.items() for name in names}


def checked_offset(name: str, value) -> float:
    """One offset of a start from hover: a state name and a finite number within its OFFSET_LIMITS."""
    if name not in STATE_NAMES:
        raise InputError(f"unknown state name {name!r}; expected one of {', '.join(STATE_NAMES)}")
    value = checked_number(value, f"the offset of {name}")
    limit, unit = OFFSET_LIMITS[name]
    if abs(value) > limit:
        raise InputError(f"the offset of {name} = {value:.6g} {unit} is outside [-{limit:.6g}, {limit:.6g}] {unit}, "
                         "the range of a start from hover")
    return value


def initial_state(offsets: dict[str, float], params: Params = R50) -> np.ndarray:
    """The hover trim state (N_STATES,) with `offsets` added to the named entries (`checked_offset`)."""
    if not isinstance(offsets, Mapping):
        raise InputError(f"offsets must be a mapping of state names to numbers, e.g. {{'phi': 0.5}}, got {offsets!r}")
    checked = {name: checked_offset(name, value) for name, value in offsets.items()}
    state = trim(params).state
    for name, value in checked.items():
        state[STATE_NAMES.index(name)] += value
    return state


def checked_duration(duration) -> float:
    """A flight's duration [s]: a whole number (>= 1) of controller samples, at most MAX_DURATION."""
    duration = checked_number(duration, "duration [s]")
    if duration > MAX_DURATION:
        raise InputError(f"duration must be at most {MAX_DURATION:g} s (one hour), got {duration!r} s")
    samples = duration / SAMPLE_TIME
    if not (samples >= 1.0 - 1e-9 and abs(samples - round(samples)) <= 1e-9):
        raise InputError(
            f"duration must be a whole number of {SAMPLE_TIME} s controller samples (at least one), got {duration!r} s"
        )
    return duration


def steps_per_sample(plant: Plant) -> int:
    """The plant's physics steps in one 20 ms controller sample."""
    steps = SAMPLE_TIME / plant.timestep
    if abs(steps - round(steps)) > 1e-9:
        raise InputError(f"plant timestep {plant.timestep} s does not divide the {SAMPLE_TIME} s sample time")
    return round(steps)


def fly(plant: Plant, controller, initial_state, duration: float = 30.0, scenario: int | None = None) -> Trajectory:
    """Closed-loop flight from `initial_state` for `duration` s; rows at t = 0, 20 ms, ..., duration.

    Each sample: measure (u, v, w, p, q, r, psi) from the true state, command, saturate, then
    hold the applied input over the next 20 ms of plant steps. The last row's command is not
    flown. Plant errors (`mjheli.errors.MjheliError` subclasses) propagate. On the reference
    model the whole loop runs compiled (`mjheli.flights.closed_loop.fly_reference`, the same kernels);
    the controller object is then left as reset. Any other `mjheli.control.interface.Controller`
    flies through `fly_controller`.
    """
    if not isinstance(controller, HoverController):
        return fly_controller(plant, controller, initial_state, duration, scenario)
    n_rows = round(checked_duration(duration) / SAMPLE_TIME) + 1
    n_steps = steps_per_sample(plant)
    plant.reset(initial_state)
    controller.reset()
    if type(plant) is ReferenceModel and np.array_equal(controller.spec.input_limits, plant.params.input_limits):
        return _fly_compiled(plant, controller, n_rows, n_steps, scenario)
    states, commanded, applied, estimates = [], [], [], []
    for row in range(n_rows):
        state = plant.state
        command = controller.command(state[MEASURED])
        held = controller.saturate(command)
        states.append(state), commanded.append(command), applied.append(held), estimates.append(controller.estimate)
        if row < n_rows - 1:
            plant.step(held, n=n_steps)
    states = np.array(states)
    return Trajectory(
        time=np.arange(n_rows) * SAMPLE_TIME, state=states, commanded=np.array(commanded),
        applied=np.array(applied), estimate=np.array(estimates), estimate_names=controller.estimate_names,
        measurement=states[:, MEASURED], plant=plant.name, design=controller.design, scenario=scenario,
    )


def fly_controller(plant: Plant, controller, initial_state, duration: float = 30.0, scenario: int | None = None) -> Trajectory:
    """`fly` with any `mjheli.control.interface.Controller`, one Python loop: every sample time it gets
    the true state's observation (OBSERVATION_NAMES); its answer, checked (`command_of`: a raise, a
    wrong shape or a non-finite value ends the flight with a ControllerError naming it and the time),
    is clipped to the plant's limits and held. Rows at the controller's sample times; it has no
    estimate to record."""
    controller = checked_controller(controller, plant.timestep)
    sample_time = float(controller.sample_time)
    duration = checked_duration(duration)
    n_rows = round(duration / sample_time) + 1
    if abs((n_rows - 1) * sample_time - duration) > 1e-9:
        raise InputError(f"duration {duration:g} s is not a whole number of the controller's {sample_time:g} s samples")
    n_steps = round(sample_time / plant.timestep)
    limits = plant.params.input_limits
    plant.reset(initial_state)
    controller.reset()
    states, commanded, applied = [], [], []
    for row in range(n_rows):
        state = plant.state
        command = command_of(controller, row * sample_time, state[: len(OBSERVATION_NAMES)].copy())
        held = np.clip(command, limits[:, 0], limits[:, 1])
        states.append(state), commanded.append(command), applied.append(held)
        if row < n_rows - 1:
            plant.step(held, n=n_steps)
    states = np.array(states)
    return Trajectory(
        time=np.arange(n_rows) * sample_time, state=states, commanded=np.array(commanded), applied=np.array(applied),
        estimate=np.zeros((n_rows, 0)), estimate_names=(), measurement=states[:, MEASURED], plant=plant.name,
        design=controller_name(controller), scenario=scenario,
    )


def _fly_compiled(plant: ReferenceModel, controller: HoverController, n_rows: int, n_steps: int, scenario) -> Trajectory:
    """`fly` on the reference model as one compiled loop."""
    states, commanded, applied = np.empty((n_rows, N_STATES)), np.empty((n_rows, 4)), np.empty((n_rows, 4))
    estimates = np.empty((n_rows, len(controller.estimate_names)))
    state = plant.state
    status, row, done, failed = fly_reference(
        plant.params.vector, plant.rotor, controller.spec.arrays, state, n_rows, n_steps, plant.timestep,
        MAX_EULER_TURN_PER_STEP, states, commanded, applied, estimates,
    )
    plant.adopt(state, min(row, n_rows - 1) * n_steps + done, status, failed)
    return Trajectory(
        time=np.arange(n_rows) * SAMPLE_TIME, state=states, commanded=commanded, applied=applied, estimate=estimates,
        estimate_names=controller.estimate_names, measurement=states[:, MEASURED], plant=plant.name,
        design=controller.design, scenario=scenario,
    )


def _angle_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a - b + np.pi) % (2.0 * np.pi) - np.pi


def state_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a - b for (..., N_STATES) states, Euler angles the short way round (plants may wrap psi)."""
    difference = np.asarray(a) - np.asarray(b)
    difference[..., EULER] = _angle_difference(np.asarray(a)[..., EULER], np.asarray(b)[..., EULER])
    return difference


def replay(plant: Plant, trajectory: Trajectory, max_deviation: float = 1.0) -> np.ndarray:
    """Fly `plant` open loop with `trajectory.applied` from `trajectory.state[0]`: (N, N_STATES) states
    at the trajectory's sample times; a flight in real conditions (`trajectory.mission`) is
    replayed in the same air and through the same servos.

    The helicopter is open-loop unstable, so small plant differences grow; once any velocity
    [m/s], Euler angle [rad] or rate [rad/s] differs from the recorded one by more than
    `max_deviation`, this raises ReplayDivergedError naming the time rather than return a
    trajectory that no longer describes the same flight; the error's `states` keep the replay
    up to the last sample that still followed the flight, so it is not lost.
    """
    n_steps = steps_per_sample(plant)
    plant.reset(trajectory.state[0])
    states = [plant.state]
    compared = np.r_[np.arange(N_STATES)[VELOCITY], np.arange(N_STATES)[EULER], np.arange(N_STATES)[RATES]]
    mission = trajectory.mission  # a flight in real conditions: the same air, the same servos
    servos = None
    if mission is not None and mission.conditions.servos is not None:
        servos = ServoBank(mission.conditions.servos, plant.params.input_limits, mission.servo[0])
    for row in range(1, len(trajectory.time)):
        time = float(trajectory.time[row])
        try:
            if mission is not None:
                plant.set_wind(mission.air[row - 1])
            if servos is None:
                state = plant.step(trajectory.applied[row - 1], n=n_steps)
            else:
                for _ in range(n_steps):
                    state = plant.step(servos.advance(trajectory.applied[row - 1], plant.timestep), n=1)
        except MjheliError as error:
            message = f"replay on the {plant.name} plant failed at t = {time:.2f} s: {error}"
            raise ReplayDivergedError(message, states=np.array(states), time=time) from error
        worst = np.abs(state_difference(state, trajectory.state[row])[compared])
        if worst.max() > max_deviation:
            name = STATE_NAMES[compared[int(np.argmax(worst))]]
            raise ReplayDivergedError(
                f"replay on the {plant.name} plant diverged at t = {time:.2f} s: "
                f"{name} differs by {worst.max():.3g} (limit {max_deviation})",
                states=np.array(states), time=time,
            )
        states.append(state)
    return np.array(states)


def replays_on_other_plants(trajectory: Trajectory, params: Params = R50) -> tuple[dict[str, np.ndarray], list[str]]:
    """The flight's inputs replayed on every other registered plant: {plant: states}, each up to
    where it stopped following the flight, and a line for each that stopped early (an Euler
    singularity, or an open-loop replay that drifted away). A flight that was on the ground is not
    replayed on a plant that models no contact: the ground held it, and nothing would hold the replay."""
    replays, notes = {}, []
    grounded = trajectory.mission is not None and bool((trajectory.mission.skid_force > 0.0).any())
    for name in PLANTS:
        if grounded and not PLANTS[name].models_contact:
            notes.append(f"{name} model: not replayed, the flight was on the ground and it models no ground contact")
        elif name != trajectory.plant:
            try:
                replays[name] = replay(make_plant(name, params), trajectory)
            except ReplayDivergedError as error:
                replays[name] = error.states
                last = trajectory.time[len(error.states) - 1]
                notes.append(f"{name} model recorded up to t = {last:g} s only: {error}")
    return replays, notes


def largest_velocity_difference(states: np.ndarray, other: np.ndarray) -> float:
    """max |body velocity difference| [m/s] between two (N, N_STATES) state histories."""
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
