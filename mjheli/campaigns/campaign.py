"""Robustness campaigns: many closed-loop flights from starts drawn over an envelope, one row each.

    campaign = Campaign(flights=1000, seed=1)                       # the default envelope, governed design
    table = run_campaign(campaign, "results.parquet")               # a pyarrow Table, also on disk

The sample (`mjheli.campaigns.envelope`) is drawn once from the seed; the flights are cut into chunks of
`chunk_size`, and each chunk is one task: its flights on the compiled reference model
(`mjheli.flights.batch.fly_batch`) for every design, and its share of the MuJoCo cross-check. A chunk
depends on nothing but its own rows, so the file is the same bit for bit whether the chunks ran
here one after the other or on any number of Dask workers (`client=`).

Finished chunks are written at once, each whole or not at all, to ``<out>.partial/``, each after
its record (SHA-256, rows, flights); running the same campaign again skips those that match their
record and hold their flights with every design, sets any other aside (``*.bad``) and flies it
again, and the complete file is written (atomically) from the chunks in order, then its SHA-256
(``<out>.sha256``), so an interrupted and resumed campaign gives the identical file and a finished
one is trusted only with its checksum. A ``.partial`` directory of another campaign is refused,
never mixed in or deleted, and ``<out>.lock`` keeps a second campaign off the same files.

With a mission file (`Campaign.mission`, models/missions/*.toml) every flight flies its plan
instead, from rest on the skids (take-off, path, landing) on the MuJoCo plant through
`mjheli.flights.mission.fly_mission`, and its touchdown (`mjheli.flights.touchdown`) is its
outcome: landed, a rough landing, never, or one of the failures.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import io
import json
import math
import os
import socket
import time
import warnings
from collections.abc import Iterator, Sequence
from concurrent.futures import CancelledError
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from mjheli.campaigns.envelope import SAMPLERS, Envelope, flight_params
from mjheli.conditions.flight_conditions import Conditions, Servos, Turbulence, Wind
from mjheli.conditions.sensor_faults import FaultRange
from mjheli.conditions.sensors import SensorSpec, sensor_spec
from mjheli.conditions.turbulence import KNOT, nearest_severity, w20_of
from mjheli.control.controller import SAMPLE_TIME
from mjheli.control.controllers import CONTROLLERS, make_controller
from mjheli.control.design import DESIGNS, ControllerDesign, make_design
from mjheli.control.fault_detection import alarms, faulty_sensor, first_detection
from mjheli.control.mission_file import mission_plan, read_mission
from mjheli.control.phases import FlightPlan, planned_duration, resting_state
from mjheli.control.trim import trim
from mjheli.errors import (
    ConditionsWarning,
    ControllerError,
    EulerSingularityError,
    GroundError,
    InputError,
    MjheliError,
    ParameterError,
    RecordingError,
    ResultsError,
    RotorConvergenceError,
)
from mjheli.flights.batch import REASONS, BatchResult, fly_batch
from mjheli.flights.flight import checked_duration, fly, saturation_share, state_difference, time_to_hover
from mjheli.flights.mission import check_above_ground, controller_for, fly_mission
from mjheli.flights.touchdown import LANDING_OUTCOMES, Touchdown, exceeded, landing_outcome, touchdown
from mjheli.physics.params import R50, Params
from mjheli.physics.state import EULER, INPUT_NAMES, N_STATES, POSITION, STATE_NAMES, U_COL, VELOCITY, Z
from mjheli.plants.registry import make_plant
from mjheli.recording.files import check_target, name_max, replace_whole

METADATA_KEY = b"mjheli.campaign"  # the campaign's description, in the Parquet schema metadata
OUTCOMES = (*REASONS, *LANDING_OUTCOMES)
TOUCHDOWN_COLUMNS = {  # a landing campaign's columns of the touchdown figures (`mjheli.flights.touchdown.Touchdown`)
    field.name: field.name if field.name.endswith("_time") else f"touchdown_{field.name}" for field in dataclasses.fields(Touchdown)
}
_VERSIONS = ("mjheli", "numpy", "numba", "mujoco", "scipy")  # what a flight's bits depend on
DASK_PATIENCE_S = 60.0  # how long a campaign waits for a Dask cluster without a worker before it gives up
_DASK_POLL_S = 1.0  # how often it looks, while no chunk finishes
# The most a campaign flies: a sample of ten million starts is 720 MB, and 1e9 s of flight is
# about a week of a compiled batch on a 2-core machine.
MAX_FLIGHTS = 10_000_000
MAX_FLIGHT_TIME_S = 1e9  # flights x designs x duration


def software() -> dict[str, str]:
    """Versions of the packages whose arithmetic the results depend on."""
    return {name: version(name) for name in _VERSIONS}


@dataclasses.dataclass(frozen=True)
class Campaign:
    """What a campaign flies: `flights` starts drawn from `envelope` by `sampler` with `seed`,
    each flown for `duration` s with every design in `designs` (made once for the nominal
    `params`, which the flights' spreads scale); `cross_check` is the share of flights flown again
    on the MuJoCo plant. `chunk_size` flights make one task and one file of partial results.
    With `height`, every flight starts that many m above flat ground (z = height is the ground,
    NED z down) and one whose skids come down to it ends there, `ground`; without it, flights in
    still air have no ground (the report's conditions) and flights in real conditions have the
    mission loop's, `Conditions().height` below the start (`ground_height`).

    With `mission` (a mission file, `mjheli.control.mission_file`), every flight flies its plan
    on the MuJoCo plant over that ground, from rest on the skids where it takes off (from the
    hover trim over the origin where it does not), in the sampled conditions and spreads: the
    envelope has no start offsets (its default then has none), nothing is cross-checked, the
    designs are built-in ones, and the duration defaults to the plan's (`planned_duration`, in
    whole seconds), never less. Defaults otherwise: the README's envelope, 30 s, 1 % cross-checked."""

    flights: int
    seed: int = 1
    sampler: str = "sobol"
    envelope: Envelope | None = None  # None: Envelope(), or one without start offsets for a mission
    designs: tuple[str, ...] = ("governed",)  # the design that recovers from the default envelope
    duration: float | None = None  # s; None: 30, or the mission's planned duration
    cross_check: float | None = None  # None: 0.01, or 0 for a mission (flown on MuJoCo already)
    chunk_size: int = 250
    params: Params = R50
    turbulence: str | None = None  # a severity of mjheli.conditions.turbulence, or "wind": its intensity from the flight's own wind
    sensors: str | None = None  # a sensor preset or file (mjheli.conditions.sensors): every flight measured through them, its own seed
    servos: bool = False  # every flight through the typical servos of mjheli.conditions.flight_conditions.Servos
    height: float | None = None  # m above the ground at the start (z = 0), as `mjheli fly --height`
    mission: str | None = None  # a mission file (models/missions/*.toml) every flight flies
    mission_text: str | None = dataclasses.field(default=None, init=False, repr=False)  # its content, read once
    fault: FaultRange | None = None  # one sensor fault drawn per flight from this range (`flight_faults`), flown with sensors

    def __post_init__(self) -> None:
        for name in ("flights", "seed", "chunk_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < (0 if name == "seed" else 1):
                raise InputError(f"{name} must be a whole number >= {0 if name == 'seed' else 1}, got {value!r}")
        if self.mission is not None:
            object.__setattr__(self, "mission", str(self.mission))
            object.__setattr__(self, "mission_text", read_mission(self.mission))
        mission = self.mission is not None
        defaults = {"envelope": Envelope(start={}) if mission else Envelope(), "cross_check": 0.0 if mission else 0.01}
        for name, default in defaults.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, default)
        if self.sampler not in SAMPLERS:
            raise InputError(f"sampler must be one of {', '.join(SAMPLERS)}, got {self.sampler!r}")
        if not self.designs or len(set(self.designs)) != len(self.designs):
            raise InputError(f"designs must name each design or controller once, got {self.designs!r}")
        for name in self.designs:
            if name not in DESIGNS and (not isinstance(name, str) or (name not in CONTROLLERS and ":" not in name)):
                raise InputError(f"unknown design {name!r}: the designs are {', '.join(DESIGNS)}; a controller is "
                                 f"{', '.join(CONTROLLERS)}, MODULE:NAME or FILE.py:NAME")
        object.__setattr__(self, "designs", tuple(self.designs))
        if not (isinstance(self.cross_check, (int, float)) and 0.0 <= self.cross_check <= 1.0):
            raise InputError(f"cross_check is a share of the flights between 0 and 1, got {self.cross_check!r}")
        if self.height is not None:
            object.__setattr__(self, "height", Conditions(height=self.height).height)  # refuses one that is not positive
        if mission:
            self._check_mission()
        self.made_designs()  # a controller that cannot be made is refused here, before anything flies
        object.__setattr__(self, "duration", self._checked_duration())
        if self.flights > MAX_FLIGHTS:
            raise InputError(f"flights = {self.flights:,} is more than the {MAX_FLIGHTS:,} a campaign flies")
        flight_time = self.flights * len(self.designs) * self.duration
        if flight_time > MAX_FLIGHT_TIME_S:
            raise InputError(f"{self.flights:,} flights x {len(self.designs)} design(s) x {self.duration:g} s is {flight_time:.3g} s of "
                             f"flight, more than the {MAX_FLIGHT_TIME_S:.0e} s a campaign flies: fly fewer or shorter flights")
        if self.ground_height is not None and self.mission is None:  # the lowest start, level (trim is at z = 0, NED z down)
            lowest = np.zeros(N_STATES)
            lowest[Z] = self.envelope.start.get("z", (0.0, 0.0))[1]
            try:
                check_above_ground(lowest, self.ground_height)  # as each start is checked (`flights_to_fly`)
            except InputError as error:
                raise InputError(f"start offsets of z up to {lowest[Z]:g} m reach the ground: {error}; keep the z range higher, "
                                 "or start higher") from None
        if self.turbulence not in (None, "wind"):
            w20_of(self.turbulence)
        if self.sensors is not None:
            try:
                sensor_spec(self.sensors)  # refuses an unknown preset or a bad file before anything flies
            except ParameterError as error:
                raise InputError(f"sensors: {error}") from None
        self._check_fault()

    def _check_fault(self) -> None:
        """A fault range needs real sensors (the faults act on their readings) and onsets within the flights."""
        if self.fault is None:
            return
        if not isinstance(self.fault, FaultRange):
            raise InputError(f"fault must be a FaultRange (see mjheli.conditions.sensor_faults.parse_fault_range), got {self.fault!r}")
        if self.sensors is None or sensor_spec(self.sensors).ideal:
            raise InputError("a fault dimension acts on the sensors' readings, and ideal sensors have none: give sensors (e.g. rtk)")
        if self.fault.onset[1] >= self.duration:
            raise InputError(f"fault onsets up to {self.fault.onset[1]:g} s reach the flights' end ({self.duration:g} s): keep them "
                             "below the duration")

    def _check_mission(self) -> None:
        """What a mission campaign needs: start offsets none, the built-in designs, no cross-check, a
        mission file that reads as a plan with a landing."""
        if self.envelope.start:
            raise InputError(f"a mission starts at rest on its skids (or from the hover trim): start offsets do not apply, "
                             f"but the envelope has {', '.join(self.envelope.start)}; leave out --range and the envelope's [start]")
        own = [name for name in self.designs if name not in DESIGNS]
        if own:
            raise InputError(f"a mission flies the built-in designs ({', '.join(DESIGNS)}), whose collective the take-off and "
                             f"the landing override on the ground; {', '.join(map(str, own))} is not one")
        if self.cross_check:
            raise InputError("a mission campaign flies every flight on the MuJoCo plant already: leave out the cross-check")
        if self.plan().landing is None:
            raise InputError(f"the mission file {self.mission} has no land phase: a mission campaign judges its landings")

    def _checked_duration(self) -> float:
        """The duration given, or its default: 30 s, or the mission's planned duration in whole
        seconds; a mission campaign's at least that."""
        if self.mission is None:
            return checked_duration(30.0 if self.duration is None else self.duration)
        planned = planned_duration(self.plan(), self.mission_start()[POSITION], 0.0, self.ground_height,
                                   tuple(self.params.input_limits[U_COL]))
        if self.duration is None:
            try:
                return checked_duration(float(math.ceil(planned)))
            except InputError as error:
                raise InputError(f"the mission {self.mission} takes {planned:.6g} s: {error}; shorten it") from None
        duration = checked_duration(self.duration)
        if duration < planned:
            raise InputError(f"duration {duration:g} s is shorter than the {planned:.2f} s the mission {self.mission} takes at "
                             "most (mjheli.control.phases.planned_duration): give at least that, or leave the duration out")
        return duration

    def plan(self) -> FlightPlan | None:
        """The mission's plan over the flights' ground, None without a mission."""
        return None if self.mission is None else mission_plan(self.mission_text, self.ground_height, self.mission)

    def mission_start(self) -> np.ndarray:
        """Where every flight starts: at rest on the skids for a mission that takes off, else the hover trim."""
        plan = self.plan()
        if plan is not None and plan.takeoff is not None:
            return resting_state(self.ground_height)
        return trim(self.params).state

    @property
    def ground_height(self) -> float | None:
        """How far below the start the flights' ground is [m], None for none."""
        if self.height is not None:
            return self.height
        return Conditions().height if self.real_conditions else None

    @property
    def real_conditions(self) -> bool:
        """Whether the flights meet wind, turbulence, sensors or servos: they are then flown one by
        one through `mjheli.flights.mission.fly_mission` instead of as a compiled batch."""
        return (bool(self.envelope.conditions) or self.turbulence is not None or self.sensors is not None or self.servos
                or self.mission is not None)

    def turbulence_warning(self) -> str | None:
        """What is inconsistent about the flights' turbulence and their winds at 20 ft (the envelope's
        wind_speed range, 0 without one), in one line, or None: the rule of
        `mjheli.conditions.flight_conditions.turbulence_warning` for the range as a whole."""
        if self.turbulence is None:
            return None
        low, high = self.envelope.conditions.get("wind_speed", (0.0, 0.0))
        if self.turbulence == "wind":
            if high > 0.0:
                return None
            return ("every flight is in calm air (no --condition wind_speed above 0), where turbulence from the wind is no "
                    "turbulence: give --condition wind_speed=LOW:HIGH, or a severity (--turbulence light|moderate|severe)")
        nearest = [nearest_severity(speed) or "calm air" for speed in (low, high)]
        if nearest == [self.turbulence] * 2:
            return None
        w20 = w20_of(self.turbulence)
        return (f"{self.turbulence} turbulence takes the wind at 20 ft to be {w20 / KNOT:.0f} kt ({w20:.3g} m/s; MIL-F-8785C "
                f"3.7.2), but the flights' winds there range over {low:g} to {high:g} m/s, nearest "
                f"{' to '.join(dict.fromkeys(nearest))}: --turbulence wind takes each flight's intensity from its own wind")

    def flight_conditions(self, values: np.ndarray) -> tuple[tuple[Conditions, ...], np.ndarray]:
        """Each flight's Conditions (its wind from the sample, the campaign's turbulence with the
        flight's own seed, the servos) and the (N, 2) turbulence and sensor seeds, drawn from the
        campaign's seed."""
        seeds = np.random.default_rng([self.seed, 2]).integers(0, 2**31 - 1, size=(self.flights, 2))
        chosen = self.envelope.condition_values(values)
        speed, direction = chosen["wind_speed"], chosen["wind_direction"]
        conditions = tuple(
            Conditions(wind=Wind(float(speed[i] * math.cos(direction[i])), float(speed[i] * math.sin(direction[i])), 0.0),
                       turbulence=None if self.turbulence is None else
                       Turbulence(None if self.turbulence == "wind" else self.turbulence, seed=int(seeds[i, 0])),
                       servos=Servos() if self.servos else None, height=self.ground_height)
            for i in range(self.flights)
        )
        return conditions, seeds

    def flight_faults(self) -> tuple | None:
        """Each flight's sensor fault drawn from `fault` with the campaign's seed (a stream of its own: the sample and the
        other seeds stay as without), None without a fault range."""
        if self.fault is None:
            return None
        rng = np.random.default_rng([self.seed, 3])
        return tuple(self.fault.draw(rng) for _ in range(self.flights))

    def description(self) -> dict:
        """Everything the results depend on, as JSON-able data: the resume key and the file's metadata."""
        return {
            "flights": self.flights, "seed": self.seed, "sampler": self.sampler, "envelope": self.envelope.to_dict(),
            "designs": list(self.designs), "duration": self.duration, "cross_check": self.cross_check,
            "chunk_size": self.chunk_size, "params": self.params.fields(), "software": software(),
            "turbulence": self.turbulence, "sensors": self.sensors, "servos": self.servos, "height": self.height,
            **({} if self.mission is None else {"mission": {"file": self.mission, "text": self.mission_text}}),
        } | ({} if self.fault is None else {"fault": self.fault.to_dict()})  # without one, the key of a campaign before faults

    @property
    def chunks(self) -> int:
        return math.ceil(self.flights / self.chunk_size)

    def flights_to_fly(self) -> tuple[np.ndarray, np.ndarray, tuple[Params, ...]]:
        """The sample (N, d), the start states (N, N_STATES) and each flight's parameters, every set
        and every start (above the ground, as the flights check it) checked before anything flies."""
        values = self.envelope.sample(self.flights, self.seed, self.sampler)
        factors = self.envelope.factors(values)
        params = tuple(flight_params(self.params, factors, i) for i in range(self.flights))
        starts = self.envelope.starts(values, self.mission_start())
        if self.ground_height is not None:
            for i, start in enumerate(starts):
                try:
                    check_above_ground(start, self.ground_height)
                except InputError as error:
                    raise InputError(f"flight {i}: {error}") from None
        return values, starts, params

    def made_designs(self) -> tuple:
        """The designs, each made once for the nominal parameters: the controller does not know
        the spread aircraft it flies. An entry not in DESIGNS is a controller
        (`mjheli.control.controllers.make_controller`: a registered name, MODULE:NAME or FILE.py:NAME)."""
        return tuple(make_design(name, self.params) if name in DESIGNS else make_controller(name, self.params)
                     for name in self.designs)

    def cross_checked(self) -> np.ndarray:
        """The flights re-flown on the MuJoCo plant: a seeded choice of round(cross_check * flights)."""
        count = round(self.cross_check * self.flights)
        return np.sort(np.random.default_rng([self.seed, 1]).choice(self.flights, size=count, replace=False))


@dataclasses.dataclass(frozen=True)
class ChunkTask:
    """One chunk's flights, self-contained: what a worker needs and nothing else."""

    index: int
    flights: np.ndarray  # (n,) flight numbers
    samples: np.ndarray  # (n, d) the envelope's sampled values
    starts: np.ndarray  # (n, N_STATES)
    params: tuple[Params, ...]  # one per flight
    designs: tuple  # ControllerDesign, or a Controller of one's own (`Campaign.made_designs`)
    names: tuple[str, ...]  # the campaign's name of each: the rows' design column
    duration: float
    height: float | None  # m above the ground at the start, None for no ground
    cross_check: np.ndarray  # (n,) bool, flown again on the MuJoCo plant
    columns: tuple[str, ...]  # names of the sample columns
    software: dict[str, str]  # the versions the client runs
    conditions: tuple[Conditions, ...] | None = None  # per flight, for campaigns in real conditions
    sensors: SensorSpec | None = None
    seeds: np.ndarray | None = None  # (n, 2) turbulence and sensor seeds
    plan: FlightPlan | None = None  # a mission campaign's: every flight flies it on the MuJoCo plant
    faults: tuple | None = None  # per flight, its SensorFault (`Campaign.flight_faults`)


def sample_columns(envelope: Envelope) -> tuple[str, ...]:
    """The sample's column names: start_<state> for start offsets, spread_<field> for spreads (the x
    of the factor 1 + x), condition_<name> for conditions."""
    prefix = {"start": "start_", "parameter": "spread_", "condition": "condition_"}
    return tuple(prefix[kind] + name for kind, name, _, _ in envelope.dimensions)


def _tasks(campaign: Campaign, skip: set[int]) -> Iterator[ChunkTask]:
    values, starts, params = campaign.flights_to_fly()
    designs = campaign.made_designs()
    names = campaign.designs
    checked = np.zeros(campaign.flights, dtype=bool)
    checked[campaign.cross_checked()] = True
    columns, versions = sample_columns(campaign.envelope), software()
    conditions, seeds = campaign.flight_conditions(values) if campaign.real_conditions else (None, None)
    sensors = (sensor_spec(campaign.sensors) if campaign.sensors else SensorSpec()) if campaign.real_conditions else None
    plan = campaign.plan()
    faults = campaign.flight_faults()
    for index in range(campaign.chunks):
        if index in skip:
            continue
        rows = slice(index * campaign.chunk_size, min((index + 1) * campaign.chunk_size, campaign.flights))
        yield ChunkTask(index, np.arange(campaign.flights)[rows], values[rows], starts[rows], params[rows], designs, names,
                        campaign.duration, campaign.ground_height, checked[rows], columns, versions,
                        None if conditions is None else conditions[rows], sensors, None if seeds is None else seeds[rows], plan,
                        None if faults is None else faults[rows])


def _reason(outcome: str, failed_at: float, impact_speed: float, final: np.ndarray, figures: Touchdown | None = None) -> str:
    """The outcome in words, with when a failed flight stopped (and how fast one came down to the
    ground) or how far from hover a flight ended; a mission flight's (`figures`: its touchdown) with
    its touchdown and the limits it broke, or whether it lifted off."""
    if outcome == "ground":
        return f"{REASONS[outcome]} at t = {failed_at:.2f} s, descending at {impact_speed:.2f} m/s"
    if outcome in ("diverged", "rotor", "singular", "controller", "tipped over"):
        return f"{(REASONS | LANDING_OUTCOMES)[outcome]} at t = {failed_at:.2f} s"
    if outcome in ("landed", "rough landing"):
        broken = exceeded(figures)
        return (f"{LANDING_OUTCOMES[outcome]} at t = {figures.touchdown_time:.2f} s, {figures.vertical_speed:.3f} m/s down, "
                f"{figures.horizontal_speed:.3f} m/s across, {figures.position_error:.3f} m from the landing point"
                + (f": {'; '.join(broken)}" if broken else ""))
    if figures is not None:  # a mission flight that did not touch down
        lifted = "" if math.isnan(figures.liftoff_time) else f", after its lift-off at t = {figures.liftoff_time:.2f} s"
        return f"did not touch down by the end of the flight{lifted}"
    if outcome == "never":
        off_hover = np.abs(state_difference(final, np.zeros(N_STATES)))  # Euler angles the short way round
        speed, angle = float(off_hover[VELOCITY].max()), float(off_hover[EULER].max())
        return f"{REASONS[outcome]} (at the end: largest |body velocity| {speed:.2f} m/s, |Euler angle| {angle:.3f} rad)"
    return REASONS[outcome]


# The outcome of a flight in real conditions that raised one of these; any other error of one
# flight (a state that stopped being finite, ...) is "diverged".
_OUTCOME_OF = ((GroundError, "ground"), (EulerSingularityError, "singular"), (RotorConvergenceError, "rotor"),
               (ControllerError, "controller"))


def _fly_mission_quietly(*args, **kwargs):
    """`fly_mission` without its ConditionsWarning: a campaign gives it once for all its flights
    (`Campaign.turbulence_warning`, in `run_campaign`)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConditionsWarning)
        return fly_mission(*args, **kwargs)


def _one_flight(task: ChunkTask, design, i: int):
    """How the chunk's flight i is flown with `design`, as (plant, duration=) -> Trajectory: in real
    conditions through `fly_mission` (a built-in design's predictor made for the sensors), with its
    sensor fault where the campaign draws one, a mission's with its plan; in still air over the
    ground with a height, else through `fly`."""
    faults = () if task.faults is None else (task.faults[i],)
    if task.plan is not None:  # a mission: from rest on the skids, on the MuJoCo plant (`_flown`)
        return functools.partial(_fly_mission_quietly, controller=controller_for(design, task.params[i], task.sensors),
                                 initial_state=task.starts[i], conditions=task.conditions[i], sensors=task.sensors,
                                 sensor_seed=int(task.seeds[i, 1]), plan=task.plan, faults=faults)
    controller = controller_for(design, task.params[i], task.sensors or SensorSpec()) if isinstance(design, ControllerDesign) else design
    if task.conditions is None:  # still air: a controller of one's own (or a design flown as the compiled batch flies it)
        if task.height is None:
            return functools.partial(fly, controller=controller, initial_state=task.starts[i])
        return functools.partial(_fly_mission_quietly, controller=controller, initial_state=task.starts[i],
                                 conditions=Conditions(height=task.height))
    return functools.partial(_fly_mission_quietly, controller=controller, initial_state=task.starts[i],
                             conditions=task.conditions[i], sensors=task.sensors, sensor_seed=int(task.seeds[i, 1]), faults=faults)


def _fly_missions(task: ChunkTask, design, indices: np.ndarray, plant_name: str,
                  record: Sequence[int] = ()) -> BatchResult:
    """The chunk's flights `indices` one by one (`_one_flight`: in their real conditions, or with a
    controller of one's own), summarised as `fly_batch` summarises a compiled batch; one flight's
    error is its outcome, and the others fly on. `record` (positions in `indices`) keeps those
    flights' trajectories, a failed one flown again up to its last recorded sample (every failed one
    with sensor faults, for the fault monitor's events up to there). A mission's flight is judged by
    its touchdown (`landing_outcome`; its figures in `touchdown`), and one that raised GroundError
    with its fuselage on the ground "tipped over"."""
    n = len(indices)
    outcome, hover, failed_at, impact_speed = [], np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    figures = None if task.plan is None else np.full((n, len(TOUCHDOWN_COLUMNS)), np.nan)
    largest, saturation, final = np.zeros((n, N_STATES)), np.full((n, len(INPUT_NAMES)), np.nan), np.zeros((n, N_STATES))
    trajectories, events = {}, [()] * n
    for j, i in enumerate(indices):
        flown = _one_flight(task, design, i)
        plant = make_plant(plant_name, task.params[i])
        try:
            flight = flown(plant, duration=task.duration)
        except MjheliError as error:
            outcome.append(next((name for cls, name in _OUTCOME_OF if isinstance(error, cls)), "diverged"))
            if task.plan is not None and isinstance(error, GroundError) and _tipped_over(plant):
                outcome[-1] = "tipped over"
            row = math.floor(plant.time / SAMPLE_TIME + 1e-9)
            failed_at[j] = row * SAMPLE_TIME
            largest[j], final[j] = np.abs(plant.state), plant.state
            if isinstance(error, GroundError):
                impact_speed[j] = error.speed
                row -= 1  # the sample at the ground is not recorded
            if (j in record or task.faults is not None) and row >= 1:
                with contextlib.suppress(MjheliError):  # it failed before its next sample: nothing more to record
                    again = flown(make_plant(plant_name, task.params[i]), duration=row * SAMPLE_TIME)
                    events[j] = again.mission.events if task.faults is not None else ()
                    if j in record:
                        trajectories[j] = again
            continue
        if task.plan is None:
            time = time_to_hover(flight)
            outcome.append("never" if time is None else "hover")
            hover[j] = np.nan if time is None else time
        else:
            landing = touchdown(flight)
            outcome.append(landing_outcome(landing))
            figures[j] = dataclasses.astuple(landing)
        largest[j], final[j] = np.abs(flight.state).max(axis=0), flight.state[-1]
        saturation[j] = list(saturation_share(flight).values())
        if j in record:
            trajectories[j] = flight
        if task.faults is not None:
            events[j] = flight.mission.events
    return BatchResult(tuple(outcome), hover, failed_at, impact_speed, largest, saturation, final, trajectories, touchdown=figures,
                       fault_events=None if task.faults is None else tuple(events))


def _tipped_over(plant) -> bool:
    """Whether anything but a skid touches the ground: the fuselage, the mission loop's tip-over."""
    return any(not contact.part.startswith("skid") for contact in plant.contacts())


def _flown(task: ChunkTask, design, indices: np.ndarray, plant_name: str,
           record: Sequence[int] = ()) -> BatchResult:
    """The chunk's flights `indices` on `plant_name` as the campaign flies them: a built-in design's
    as a compiled batch in still air, one by one in real conditions; a controller of one's own's
    one by one (a mission's on the MuJoCo plant, `fly_chunk`)."""
    if task.conditions is None and isinstance(design, ControllerDesign):
        return fly_batch(task.starts[indices], task.duration, design, [task.params[i] for i in indices], plant=plant_name,
                         record=record, height=task.height)
    return _fly_missions(task, design, indices, plant_name, record)


def _replaced(result: BatchResult, flights: np.ndarray, other: BatchResult) -> BatchResult:
    """`result` with its `flights` replaced by `other`, which flew them in that order."""
    outcome = list(result.outcome)
    for j, i in enumerate(flights):
        outcome[i] = other.outcome[j]
    arrays = {}
    for name in ("time_to_hover", "failed_at", "impact_speed", "largest", "saturation", "final"):
        arrays[name] = getattr(result, name).copy()
        arrays[name][flights] = getattr(other, name)
    if result.fault_events is not None:
        events = list(result.fault_events)
        for j, i in enumerate(flights):
            events[i] = other.fault_events[j]
        arrays["fault_events"] = tuple(events)
    return dataclasses.replace(result, outcome=tuple(outcome), **arrays)


def fly_chunk(task: ChunkTask) -> pa.Table:
    """The chunk's rows, flight-major then design: its flights on the reference model for each
    design, those that met the reference model's Euler singularity judged by their flight on the
    MuJoCo plant instead (which has none), and the cross-checked ones again on the MuJoCo plant;
    a mission's flights on the MuJoCo plant (the reference model has no ground contact), with
    their touchdown figures."""
    here = software()
    if here != task.software:
        raise ResultsError(f"this worker runs {here}, the campaign {task.software}: the flights would not be the same bits; "
                           "install the same versions on every worker")
    parts = []
    checked = np.flatnonzero(task.cross_check)
    everyone = np.arange(len(task.flights))
    for name, design in zip(task.names, task.designs):
        judge = "reference" if task.plan is None else "mujoco"
        reference = _flown(task, design, everyone, judge)
        singular = np.flatnonzero(np.array(reference.outcome) == "singular")
        result = _replaced(reference, singular, _flown(task, design, singular, "mujoco")) if len(singular) else reference
        landings = [None] * len(task.flights) if result.touchdown is None else [Touchdown(*row) for row in result.touchdown]
        reasons = [_reason(*flight) for flight in zip(result.outcome, result.failed_at, result.impact_speed, result.final, landings)]
        judged_by = [judge] * len(task.flights)
        for i in singular:
            met = reference.failed_at[i]
            reasons[i] += f"; on the MuJoCo plant, as the reference model met the 3-2-1 Euler singularity at t = {met:.2f} s"
            judged_by[i] = "mujoco"
        mujoco_outcome = [None] * len(task.flights)
        mujoco_time = np.full(len(task.flights), np.nan)
        if len(checked):
            again = _flown(task, design, checked, "mujoco")
            for j, i in enumerate(checked):
                mujoco_outcome[i], mujoco_time[i] = again.outcome[j], again.time_to_hover[j]
        columns = {"flight": pa.array(task.flights, pa.int64()), "design": pa.array([name] * len(task.flights))}
        columns |= {name: task.samples[:, k] for k, name in enumerate(task.columns)}
        columns |= {
            "outcome": pa.array(result.outcome),
            "reason": pa.array(reasons),
            "judged_by": pa.array(judged_by),
            "time_to_hover": pa.array(result.time_to_hover, from_pandas=True),  # NaN -> null
            "failed_at": pa.array(result.failed_at, from_pandas=True),
            "impact_speed": pa.array(result.impact_speed, from_pandas=True),
        }
        if result.touchdown is not None:
            columns |= {column: pa.array(result.touchdown[:, k], from_pandas=True)  # NaN -> null, as the times above
                        for k, column in enumerate(TOUCHDOWN_COLUMNS.values())}
        columns |= {f"largest_{name}": result.largest[:, k] for k, name in enumerate(STATE_NAMES)}
        columns |= {f"saturation_{name}": result.saturation[:, k] for k, name in enumerate(INPUT_NAMES)}
        columns |= {f"final_{name}": result.final[:, k] for k, name in enumerate(STATE_NAMES)}
        columns |= {f"initial_{name}": task.starts[:, k] for k, name in enumerate(STATE_NAMES)}
        columns |= {"mujoco_outcome": pa.array(mujoco_outcome, pa.string()),
                    "mujoco_time_to_hover": pa.array(mujoco_time, from_pandas=True)}
        if task.seeds is not None:
            columns |= {"turbulence_seed": pa.array(task.seeds[:, 0], pa.int64()), "sensor_seed": pa.array(task.seeds[:, 1], pa.int64())}
        if task.faults is not None:
            columns |= _fault_columns(task.faults, result.fault_events)
        parts.append(pa.table(columns))
    table = pa.concat_tables(parts)
    order = np.lexsort((np.repeat(np.arange(len(parts)), len(task.flights)), table["flight"].to_numpy()))
    return table.take(pa.array(order))


def _fault_columns(faults, events) -> dict:
    """The rows' fault columns: the fault drawn (channel, kind, size, onset, end), whether and after how long
    the monitor found it (the first alarm from its onset on, `first_detection`), whether it named the faulty sensor, and the
    alarms before the onset."""
    found = [first_detection(mine, fault.start) for fault, mine in zip(faults, events)]
    return {
        "fault_channel": pa.array([fault.channel for fault in faults]),
        "fault_kind": pa.array([fault.kind for fault in faults]),
        "fault_size": pa.array([fault.size for fault in faults], pa.float64()),
        "fault_onset": pa.array([fault.start for fault in faults], pa.float64()),
        "fault_end": pa.array([fault.end for fault in faults], pa.float64()),  # inf: to the end of the flight
        "fault_detected": pa.array([event is not None for event in found]),
        "fault_delay": pa.array([math.nan if event is None else event.time - fault.start for fault, event in zip(faults, found)],
                                from_pandas=True),
        "fault_isolated": pa.array([event is not None and event.sensor == faulty_sensor(fault.channel)
                                    for fault, event in zip(faults, found)]),
        "fault_false_alarms": pa.array([sum(event.time < fault.start - 1e-9 for event in alarms(mine))
                                        for fault, mine in zip(faults, events)], pa.int64()),
    }


def fly_again(campaign: Campaign, wanted: Sequence[tuple[int, str, str]]) -> list[tuple[Params, BatchResult]]:
    """Flights of `campaign` flown again and recorded exactly as the campaign flew them (their
    parameters, conditions, turbulence and sensor seeds, sensors, servos, design, duration and
    height): for each (flight number, design, plant) the flight's parameters and its one-flight
    result, whose `trajectories[0]` is the flight up to where it ended (none if it failed in its
    first sample)."""
    chunks = {flight // campaign.chunk_size for flight, _, _ in wanted}
    tasks = {task.index: task for task in _tasks(campaign, set(range(campaign.chunks)) - chunks)}
    flown = []
    for flight, design, plant in wanted:
        task = tasks[flight // campaign.chunk_size]
        index = flight - int(task.flights[0])
        made = task.designs[task.names.index(design)]
        flown.append((task.params[index], _flown(task, made, np.array([index]), plant, record=[0])))
    return flown


class CampaignWarning(UserWarning):
    """Something about a campaign's files that was mended, not refused: partial results that could
    not be trusted, set aside and flown again, or the lock of a process that was killed, taken over."""


def _parquet_bytes(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    pq.write_table(table.combine_chunks(), sink)
    return sink.getvalue()


def _readable(expected_rows: int):
    def verify(path: str) -> None:
        try:
            rows = pq.read_metadata(path).num_rows
        except (OSError, pa.ArrowException) as error:
            raise ResultsError(f"the results written to {path} do not read back: {error}") from error
        if rows != expected_rows:
            raise ResultsError(f"the results written to {path} hold {rows} rows, not {expected_rows}")
    return verify


def _write(path: Path, data: bytes, verify) -> None:
    """`data` into `path`, whole or not at all (`files.replace_whole`), checked by `verify`."""
    try:
        replace_whole(path, data, verify=verify)
    except ResultsError:
        raise
    except OSError as error:
        raise ResultsError(f"cannot write the results {path}: {error.strerror or error}") from error


def _write_text(path: Path, text: str) -> None:
    """`text` into `path`, whole or not at all: a full disk leaves the older file or none, never a short one."""
    data = text.encode()

    def verify(temporary: str) -> None:
        if Path(temporary).read_bytes() != data:
            raise ResultsError(f"{path} does not read back as it was written")

    _write(path, data, verify)


def _sha256(path: Path) -> str:
    with path.open("rb") as file:
        return hashlib.file_digest(file, "sha256").hexdigest()


def partial_directory(out: Path) -> Path:
    return out.with_name(out.name + ".partial")


def checksum_path(out: Path) -> Path:
    """Where the SHA-256 of a finished results file is kept, as `sha256sum` writes it (`sha256sum -c` checks it)."""
    return out.with_name(out.name + ".sha256")


def lock_path(out: Path) -> Path:
    """The file a running campaign holds locked while it writes `out` and its partial results."""
    return out.with_name(out.name + ".lock")


def _chunk_path(directory: Path, index: int) -> Path:
    return directory / f"chunk-{index:06d}.parquet"


def _record_path(directory: Path, index: int) -> Path:
    """A chunk's record: the SHA-256, rows and flights of its file, written before the file itself."""
    return directory / f"chunk-{index:06d}.json"


def _chunk_flights(campaign: Campaign, index: int) -> np.ndarray:
    return np.arange(index * campaign.chunk_size, min((index + 1) * campaign.chunk_size, campaign.flights))


def _key(description: dict) -> str:
    """A digest of the campaign's description: a chunk's record names the campaign it belongs to."""
    return hashlib.sha256(json.dumps(description, sort_keys=True).encode()).hexdigest()


def _record(campaign: Campaign, index: int, key: str) -> dict:
    """What a chunk's record says, less the file's SHA-256."""
    flights = _chunk_flights(campaign, index)
    return {"campaign": key, "rows": len(flights) * len(campaign.designs), "flights": [int(flights[0]), int(flights[-1])]}


def _rows_fault(table: pa.Table, flights: np.ndarray, designs: tuple[str, ...]) -> str | None:
    """What keeps `table` from being the rows of `flights` x `designs` (flight-major, then the
    designs in order, each pair once), or None."""
    expected = len(flights) * len(designs)
    if table.num_rows != expected:
        return f"it holds {table.num_rows} rows, not {expected} ({len(flights)} flights x {len(designs)} designs)"
    if "flight" not in table.column_names or "design" not in table.column_names:
        return "it has no flight or design column"
    flight = table["flight"].fill_null(-1).to_numpy()
    design = pc.index_in(table["design"], value_set=pa.array(designs)).fill_null(-1).to_numpy()
    if not (np.array_equal(flight, np.repeat(flights, len(designs)))
            and np.array_equal(design, np.tile(np.arange(len(designs)), len(flights)))):
        return f"its rows are not flights {flights[0]}-{flights[-1]}, each once with every design"
    return None


def _trusted_chunk(directory: Path, campaign: Campaign, index: int, key: str) -> pa.Table:
    """Chunk `index` of the partial results, once its file is the one its record describes and
    holds the chunk's flights; ResultsError saying what does not match."""
    try:
        record = json.loads(_record_path(directory, index).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ResultsError(f"it has no record {_record_path(directory, index).name}") from None
    except (OSError, ValueError) as error:
        raise ResultsError(f"its record cannot be read ({error})") from None
    wanted = _record(campaign, index, key)
    differ = [name for name in wanted if not isinstance(record, dict) or record.get(name) != wanted[name]]
    if differ:
        raise ResultsError(f"its record is not this chunk's (it differs in: {', '.join(differ)})")
    path = _chunk_path(directory, index)
    if _sha256(path) != record.get("sha256"):
        raise ResultsError("its SHA-256 is not the one recorded when it was written")
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as error:
        raise ResultsError(f"it cannot be read ({error})") from None
    fault = _rows_fault(table, _chunk_flights(campaign, index), campaign.designs)
    if fault:
        raise ResultsError(fault)
    return table


def _set_aside(path: Path) -> Path:
    """Rename `path` to the first free NAME.bad, NAME.bad-2, ...: kept, out of the way."""
    aside, attempt = path.with_name(path.name + ".bad"), 1
    while aside.exists():
        attempt += 1
        aside = path.with_name(f"{path.name}.bad-{attempt}")
    path.rename(aside)
    return aside


def _finished_chunks(directory: Path, campaign: Campaign, description: dict) -> dict[int, pa.Table]:
    """The chunks a partial directory holds that can be trusted, after checking it is this
    campaign's; any other chunk file is set aside (with its record) to be flown again, saying so."""
    key = directory / "campaign.json"
    try:
        held = json.loads(key.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise ResultsError(f"{directory} holds partial results that cannot be read ({error}); "
                           "delete it to start the campaign afresh") from None
    if held != description:
        differ = sorted(name for name in description if not isinstance(held, dict) or held.get(name) != description[name])
        raise ResultsError(f"{directory} holds partial results of another campaign (it differs in: {', '.join(differ)}); "
                           "run that campaign again to finish it, or delete the directory to start this one")
    finished, digest = {}, _key(description)
    for index in range(campaign.chunks):
        path = _chunk_path(directory, index)
        if not path.exists():
            continue  # not flown yet (a record without its file: killed between the two writes)
        try:
            finished[index] = _trusted_chunk(directory, campaign, index, digest)
        except ResultsError as fault:
            try:
                aside = [_set_aside(p).name for p in (path, _record_path(directory, index)) if p.exists()]
            except OSError as error:
                raise ResultsError(f"partial result {path} cannot be trusted ({fault}) and cannot be set aside "
                                   f"({error.strerror or error}); move it away and run the campaign again") from None
            warnings.warn(f"partial result {path} cannot be trusted ({fault}): set aside as {' and '.join(aside)}; "
                          "flying its chunk again", CampaignWarning, stacklevel=3)
    return finished


def _new_partial_directory(directory: Path, description: dict) -> None:
    """Make the partial directory with the campaign's description in it; on failure, leave none."""
    try:
        directory.mkdir()
    except OSError as error:
        raise ResultsError(f"cannot keep partial results in {directory}: {error.strerror or error}") from error
    try:
        _write_text(directory / "campaign.json", json.dumps(description, indent=1))
    except ResultsError:
        with contextlib.suppress(OSError):
            directory.rmdir()
        raise


def _keep_chunk(directory: Path, campaign: Campaign, index: int, rows: pa.Table, key: str) -> None:
    """A finished chunk into the partial directory: its record first, then its file, each whole or
    not at all (a record without its file is a chunk not flown yet)."""
    data = _parquet_bytes(rows)
    _write_text(_record_path(directory, index), json.dumps({**_record(campaign, index, key), "sha256": hashlib.sha256(data).hexdigest()}))
    _write(_chunk_path(directory, index), data, _readable(rows.num_rows))


def _remove_partial_directory(directory: Path, campaign: Campaign, target: Path) -> None:
    """Remove the partial results once `target` holds them all; a directory that holds files set
    aside (or anyone else's) is kept, saying so."""
    try:
        for index in range(campaign.chunks):
            _chunk_path(directory, index).unlink(missing_ok=True)
            _record_path(directory, index).unlink(missing_ok=True)
        (directory / "campaign.json").unlink(missing_ok=True)
        left = sorted(p.name for p in directory.iterdir())
        if not left:
            directory.rmdir()
    except OSError as error:
        raise ResultsError(f"the results are complete in {target}, but its partial results in {directory} cannot be "
                           f"removed ({error.strerror or error}): delete that directory") from None
    if left:
        warnings.warn(f"the results are complete; {directory} is kept for what else it holds ({', '.join(left)}): "
                      "look at it, then delete it", CampaignWarning, stacklevel=3)


def completed(out: Path, description: dict) -> pa.Table | None:
    """The table in `out` if it is this campaign's complete result, checked against its SHA-256
    (`checksum_path`); None where `out` is another file (replaced once this campaign is complete).
    A file of this campaign that does not match its checksum is a ResultsError."""
    if not out.is_file():
        return None
    try:
        held = json.loads((pq.read_schema(out).metadata or {}).get(METADATA_KEY, b"null"))
    except (OSError, ValueError, pa.ArrowException):
        return None  # not a campaign's results: the file is replaced once this campaign is complete
    if held != description:
        return None
    checksum = checksum_path(out)
    try:
        recorded = checksum.read_text(encoding="utf-8").split()[0]
    except (OSError, UnicodeDecodeError, IndexError):
        recorded = None
    if recorded != _sha256(out):
        state = "does not match its checksum in" if recorded else "has no readable checksum"
        raise ResultsError(f"{out} holds this campaign's results but {state} {checksum}, so it may have changed since it "
                           "was written: delete it and run the campaign again to fly it anew")
    return pq.read_table(out)


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold `lock_path(out)` while this process writes `out` and its partial results. Another
    campaign holding it is refused, naming its process; a lock file that nobody holds is the
    mark of a campaign killed on the way (the system releases a dead process's lock): it is
    taken over, saying so."""
    path = lock_path(out)
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as error:
            raise ResultsError(f"cannot lock the results {out}: {path}: {error.strerror or error}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            holder = _holder(fd)
            os.close(fd)
            if isinstance(error, BlockingIOError):
                raise ResultsError(f"another campaign is writing {out}: {path} is held by {holder}; wait for it to finish, "
                                   "or stop it") from None
            raise ResultsError(f"cannot lock the results {out}: {path}: {error.strerror or error}") from None
        with contextlib.suppress(FileNotFoundError):
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                break
        os.close(fd)  # its holder removed it as this process opened it: lock the new one
    try:
        left = os.pread(fd, 4096, 0)
        if left:
            warnings.warn(f"taking over {path}, left by {_holder(fd)}, which has stopped", CampaignWarning, stacklevel=4)
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname()}).encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            path.unlink()
        os.close(fd)


def _holder(fd: int) -> str:
    """The process a lock file names, in words."""
    try:
        holder = json.loads(os.pread(fd, 4096, 0))
        return f"process {int(holder['pid'])} on {holder['host']}"
    except (OSError, ValueError, TypeError, KeyError):
        return "another process"


def _chunk_results(tasks: list[ChunkTask], client) -> Iterator[tuple[int, pa.Table]]:
    """(chunk index, rows) as chunks finish: here, one after the other, or on a Dask client's
    workers (a task lost with its worker is run again by Dask's scheduler). A cluster that has no
    worker for DASK_PATIENCE_S, or that lost its scheduler, is a ResultsError."""
    if client is None:
        for task in tasks:
            yield task.index, fly_chunk(task)
        return
    from distributed import wait

    address = client.scheduler.address  # the client forgets it once it has lost the scheduler
    futures = {client.submit(fly_chunk, task, pure=False): task.index for task in tasks}
    pending, alone_since = set(futures), None
    try:
        while pending:
            try:
                done, pending = wait(pending, timeout=_DASK_POLL_S, return_when="FIRST_COMPLETED")
                finished = [(futures[future], future.result()) for future in done]
            except TimeoutError:
                finished = []
            except CancelledError:  # what Dask makes of every future when the client loses its scheduler
                raise ResultsError(f"lost the Dask scheduler {address}") from None
            yield from finished
            if finished or _workers(client):
                alone_since = None
            elif alone_since is None:
                alone_since = time.monotonic()
            elif time.monotonic() - alone_since > DASK_PATIENCE_S:
                raise ResultsError(f"the Dask scheduler {address} has had no worker for {DASK_PATIENCE_S:g} s")
    finally:  # interrupted or failed: the cluster stops flying chunks nobody will write
        with contextlib.suppress(Exception):  # a client that lost its scheduler cannot cancel
            client.cancel(list(futures))


def _workers(client) -> int:
    """How many workers the client's scheduler has (0 where it cannot say)."""
    try:
        return len(client.nthreads())
    except (OSError, TimeoutError, ValueError):
        return 0


def run_campaign(campaign: Campaign, out: str | Path, *, client=None, progress: bool = True) -> pa.Table:
    """Fly `campaign` (resuming from ``<out>.partial`` where it stopped) and write `out`, then its
    SHA-256 beside it (`checksum_path`); returns the table. `client`: a `distributed.Client` to fly
    the chunks on its workers. `progress`: a progress bar on stderr while on a terminal (tqdm).
    Partial results that cannot be trusted are set aside and flown again, with a CampaignWarning;
    turbulence that contradicts the flights' winds is flown with a ConditionsWarning."""
    try:
        target = check_target(out, "the results")
    except RecordingError as error:
        raise ResultsError(str(error)) from None
    directory = partial_directory(target)
    longest = len(os.fsencode(directory.name))  # of the names beside the results: OUT.partial, OUT.sha256, OUT.lock
    if longest > name_max(target.parent):
        most = name_max(target.parent) - (longest - len(os.fsencode(target.name)))
        raise ResultsError(f"cannot write the results to {str(out)!r}: the partial results beside it, {target.name}.partial, would be "
                           f"a name too long for the file system; give the results a name of at most {most} bytes")
    description = campaign.description()
    with _locked(target):
        try:
            done = completed(target, description)
        except ResultsError:
            if not directory.exists():
                raise
            done = None  # written, then killed before its checksum: the partial results write it again
        if done is not None:
            return done
        tasks = list(_tasks(campaign, set()))  # every flight's parameters, and the designs, made before anything is written
        inconsistent = campaign.turbulence_warning()
        if inconsistent:
            warnings.warn(inconsistent, ConditionsWarning, stacklevel=2)
        if directory.exists():
            finished = _finished_chunks(directory, campaign, description)
        else:
            _new_partial_directory(directory, description)
            finished = {}
        key = _key(description)
        from tqdm import tqdm

        total = campaign.flights * len(campaign.designs)
        try:
            with tqdm(total=total, initial=sum(t.num_rows for t in finished.values()), unit="flight",
                      disable=None if progress else True, desc="campaign", smoothing=0.1) as bar:
                for index, rows in _chunk_results([task for task in tasks if task.index not in finished], client):
                    _keep_chunk(directory, campaign, index, rows, key)
                    finished[index] = rows
                    bar.update(rows.num_rows)
            table = pa.concat_tables([finished[i] for i in range(campaign.chunks)])
            fault = _rows_fault(table, np.arange(campaign.flights), campaign.designs)
            if fault:
                raise ResultsError(f"the campaign's rows are wrong: {fault}")
            table = table.replace_schema_metadata({METADATA_KEY: json.dumps(description).encode()})
            data = _parquet_bytes(table)
            _write(target, data, _readable(table.num_rows))
            _write_text(checksum_path(target), f"{hashlib.sha256(data).hexdigest()}  {target.name}\n")
        except ResultsError as error:
            raise ResultsError(f"{error}; the finished chunks are kept in {directory}: run the same campaign again to "
                               "resume") from None
        _remove_partial_directory(directory, campaign, target)
    return table
