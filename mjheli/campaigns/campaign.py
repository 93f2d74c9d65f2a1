"""Robustness campaigns: many closed-loop flights from starts drawn over an envelope, one row each.

    campaign = Campaign(flights=1000, seed=1)                       # the default envelope, governed design
    table = run_campaign(campaign, "results.parquet")               # a pyarrow Table, also on disk

The sample (`mjheli.campaigns.envelope`) is drawn once from the seed; the flights are cut into chunks of
`chunk_size`, and each chunk is one task: its flights on the compiled reference model
(`mjheli.flights.batch.fly_batch`) for every design, and its share of the MuJoCo cross-check. A chunk
depends on nothing but its own rows, so the file is the same bit for bit whether the chunks ran
here one after the other or on any number of Dask workers (`client=`).

Finished chunks are written at once, each whole or not at all, to ``<out>.partial/``; running
the same campaign again skips them, and the complete file is written (atomically) from the
chunks in order, so an interrupted and resumed campaign gives the identical file. A
``.partial`` directory of another campaign is refused, never mixed in or deleted.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import shutil
from collections.abc import Iterator
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mjheli.campaigns.envelope import SAMPLERS, Envelope, flight_params
from mjheli.conditions.flight_conditions import Conditions, Servos, Turbulence, Wind
from mjheli.conditions.sensors import SensorSpec, sensor_spec
from mjheli.conditions.turbulence import w20_of
from mjheli.control.controller import SAMPLE_TIME
from mjheli.control.design import DESIGNS, ControllerDesign, make_design
from mjheli.control.trim import trim
from mjheli.errors import (
    DivergenceError,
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
from mjheli.flights.flight import checked_duration, saturation_share, state_difference, time_to_hover
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.physics.params import R50, Params
from mjheli.physics.state import EULER, INPUT_NAMES, N_STATES, STATE_NAMES, VELOCITY
from mjheli.plants.registry import make_plant
from mjheli.recording.files import check_target, replace_whole

METADATA_KEY = b"mjheli.campaign"  # the campaign's description, in the Parquet schema metadata
OUTCOMES = tuple(REASONS)
_VERSIONS = ("mjheli", "numpy", "numba", "mujoco", "scipy")  # what a flight's bits depend on


def software() -> dict[str, str]:
    """Versions of the packages whose arithmetic the results depend on."""
    return {name: version(name) for name in _VERSIONS}


@dataclasses.dataclass(frozen=True)
class Campaign:
    """What a campaign flies: `flights` starts drawn from `envelope` by `sampler` with `seed`,
    each flown for `duration` s with every design in `designs` (made once for the nominal
    `params`, which the flights' spreads scale); `cross_check` is the share of flights flown again
    on the MuJoCo plant. `chunk_size` flights make one task and one file of partial results."""

    flights: int
    seed: int = 1
    sampler: str = "sobol"
    envelope: Envelope = dataclasses.field(default_factory=Envelope)
    designs: tuple[str, ...] = ("governed",)  # the design that recovers from the default envelope
    duration: float = 30.0
    cross_check: float = 0.01
    chunk_size: int = 250
    params: Params = R50
    turbulence: str | None = None  # a severity of mjheli.conditions.turbulence: every flight in Dryden turbulence, its own seed
    sensors: str | None = None  # a sensor preset or file (mjheli.conditions.sensors): every flight measured through them, its own seed
    servos: bool = False  # every flight through the typical servos of mjheli.conditions.flight_conditions.Servos

    def __post_init__(self) -> None:
        for name in ("flights", "seed", "chunk_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < (0 if name == "seed" else 1):
                raise InputError(f"{name} must be a whole number >= {0 if name == 'seed' else 1}, got {value!r}")
        if self.sampler not in SAMPLERS:
            raise InputError(f"sampler must be one of {', '.join(SAMPLERS)}, got {self.sampler!r}")
        if not self.designs or len(set(self.designs)) != len(self.designs):
            raise InputError(f"designs must name each design once, got {self.designs!r}")
        unknown = [d for d in self.designs if d not in DESIGNS]
        if unknown:
            raise InputError(f"unknown design(s) {unknown}: the designs are {', '.join(DESIGNS)}")
        object.__setattr__(self, "designs", tuple(self.designs))
        object.__setattr__(self, "duration", checked_duration(self.duration))
        if not (isinstance(self.cross_check, (int, float)) and 0.0 <= self.cross_check <= 1.0):
            raise InputError(f"cross_check is a share of the flights between 0 and 1, got {self.cross_check!r}")
        if self.turbulence is not None:
            w20_of(self.turbulence)
        if self.sensors is not None:
            try:
                sensor_spec(self.sensors)  # refuses an unknown preset or a bad file before anything flies
            except ParameterError as error:
                raise InputError(f"sensors: {error}") from None

    @property
    def real_conditions(self) -> bool:
        """Whether the flights meet wind, turbulence, sensors or servos: they are then flown one by
        one through `mjheli.flights.mission.fly_mission` instead of as a compiled batch."""
        return bool(self.envelope.conditions) or self.turbulence is not None or self.sensors is not None or self.servos

    def flight_conditions(self, values: np.ndarray) -> tuple[tuple[Conditions, ...], np.ndarray]:
        """Each flight's Conditions (its wind from the sample, the campaign's turbulence with the
        flight's own seed, the servos) and the (N, 2) turbulence and sensor seeds, drawn from the
        campaign's seed."""
        seeds = np.random.default_rng([self.seed, 2]).integers(0, 2**31 - 1, size=(self.flights, 2))
        chosen = self.envelope.condition_values(values)
        speed, direction = chosen["wind_speed"], chosen["wind_direction"]
        conditions = tuple(
            Conditions(wind=Wind(float(speed[i] * math.cos(direction[i])), float(speed[i] * math.sin(direction[i])), 0.0),
                       turbulence=None if self.turbulence is None else Turbulence(self.turbulence, seed=int(seeds[i, 0])),
                       servos=Servos() if self.servos else None)
            for i in range(self.flights)
        )
        return conditions, seeds
    def description(self) -> dict:
        """Everything the results depend on, as JSON-able data: the resume key and the file's metadata."""
        return {
            "flights": self.flights, "seed": self.seed, "sampler": self.sampler, "envelope": self.envelope.to_dict(),
            "designs": list(self.designs), "duration": self.duration, "cross_check": self.cross_check,
            "chunk_size": self.chunk_size, "params": self.params.fields(), "software": software(),
            "turbulence": self.turbulence, "sensors": self.sensors, "servos": self.servos,
        }

    @property
    def chunks(self) -> int:
        return math.ceil(self.flights / self.chunk_size)

    def flights_to_fly(self) -> tuple[np.ndarray, np.ndarray, tuple[Params, ...]]:
        """The sample (N, d), the start states (N, N_STATES) and each flight's parameters, every set
        checked before anything flies."""
        values = self.envelope.sample(self.flights, self.seed, self.sampler)
        factors = self.envelope.factors(values)
        params = tuple(flight_params(self.params, factors, i) for i in range(self.flights))
        return values, self.envelope.starts(values, trim(self.params).state), params

    def made_designs(self) -> tuple[ControllerDesign, ...]:
        """The designs, each made once for the nominal parameters: the controller does not know
        the spread aircraft it flies."""
        return tuple(make_design(name, self.params) for name in self.designs)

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
    designs: tuple[ControllerDesign, ...]
    duration: float
    cross_check: np.ndarray  # (n,) bool, flown again on the MuJoCo plant
    columns: tuple[str, ...]  # names of the sample columns
    software: dict[str, str]  # the versions the client runs
    conditions: tuple[Conditions, ...] | None = None  # per flight, for campaigns in real conditions
    sensors: SensorSpec | None = None
    seeds: np.ndarray | None = None  # (n, 2) turbulence and sensor seeds


def sample_columns(envelope: Envelope) -> tuple[str, ...]:
    """The sample's column names: start_<state> for start offsets, spread_<field> for spreads (the x
    of the factor 1 + x), condition_<name> for conditions."""
    prefix = {"start": "start_", "parameter": "spread_", "condition": "condition_"}
    return tuple(prefix[kind] + name for kind, name, _, _ in envelope.dimensions)


def _tasks(campaign: Campaign, skip: set[int]) -> Iterator[ChunkTask]:
    values, starts, params = campaign.flights_to_fly()
    designs = campaign.made_designs()
    checked = np.zeros(campaign.flights, dtype=bool)
    checked[campaign.cross_checked()] = True
    columns, versions = sample_columns(campaign.envelope), software()
    conditions, seeds = campaign.flight_conditions(values) if campaign.real_conditions else (None, None)
    sensors = (sensor_spec(campaign.sensors) if campaign.sensors else SensorSpec()) if campaign.real_conditions else None
    for index in range(campaign.chunks):
        if index in skip:
            continue
        rows = slice(index * campaign.chunk_size, min((index + 1) * campaign.chunk_size, campaign.flights))
        yield ChunkTask(index, np.arange(campaign.flights)[rows], values[rows], starts[rows], params[rows], designs,
                        campaign.duration, checked[rows], columns, versions,
                        None if conditions is None else conditions[rows], sensors, None if seeds is None else seeds[rows])


def _reason(outcome: str, failed_at: float, final: np.ndarray) -> str:
    """The outcome in words, with when a failed flight stopped or how far from hover a flight ended."""
    if outcome in ("diverged", "rotor", "singular"):
        return f"{REASONS[outcome]} at t = {failed_at:.2f} s"
    if outcome == "never":
        off_hover = np.abs(state_difference(final, np.zeros(N_STATES)))  # Euler angles the short way round
        speed, angle = float(off_hover[VELOCITY].max()), float(off_hover[EULER].max())
        return f"{REASONS[outcome]} (at the end: largest |body velocity| {speed:.2f} m/s, |Euler angle| {angle:.3f} rad)"
    return REASONS[outcome]


_OUTCOME_OF = ((GroundError, "diverged"), (DivergenceError, "diverged"), (EulerSingularityError, "singular"),
               (RotorConvergenceError, "rotor"))


def _fly_missions(task: ChunkTask, design: ControllerDesign, indices: np.ndarray, plant_name: str) -> BatchResult:
    """The chunk's flights `indices` in their real conditions, one by one through `fly_mission`,
    summarised as `fly_batch` summarises a compiled batch."""
    n = len(indices)
    outcome, hover, failed_at = [], np.full(n, np.nan), np.full(n, np.nan)
    largest, saturation, final = np.zeros((n, N_STATES)), np.full((n, len(INPUT_NAMES)), np.nan), np.zeros((n, N_STATES))
    for j, i in enumerate(indices):
        plant = make_plant(plant_name, task.params[i])
        controller = controller_for(design, task.params[i], task.sensors)
        try:
            flight = fly_mission(plant, controller, task.starts[i], task.duration, conditions=task.conditions[i],
                                 sensors=task.sensors, sensor_seed=int(task.seeds[i, 1]))
        except MjheliError as error:
            kind = next((name for cls, name in _OUTCOME_OF if isinstance(error, cls)), None)
            if kind is None:
                raise
            outcome.append(kind)
            failed_at[j] = math.floor(plant.time / SAMPLE_TIME + 1e-9) * SAMPLE_TIME
            largest[j], final[j] = np.abs(plant.state), plant.state
            continue
        time = time_to_hover(flight)
        outcome.append("never" if time is None else "hover")
        hover[j] = np.nan if time is None else time
        largest[j], final[j] = np.abs(flight.state).max(axis=0), flight.state[-1]
        saturation[j] = list(saturation_share(flight).values())
    return BatchResult(tuple(outcome), hover, failed_at, largest, saturation, final, {})


def fly_chunk(task: ChunkTask) -> pa.Table:
    """The chunk's rows, flight-major then design: its flights on the reference model for each
    design, and the cross-checked ones again on the MuJoCo plant."""
    here = software()
    if here != task.software:
        raise ResultsError(f"this worker runs {here}, the campaign {task.software}: the flights would not be the same bits; "
                           "install the same versions on every worker")
    parts = []
    checked = np.flatnonzero(task.cross_check)
    everyone = np.arange(len(task.flights))
    for design in task.designs:
        if task.conditions is None:
            result = fly_batch(task.starts, task.duration, design, list(task.params))
        else:
            result = _fly_missions(task, design, everyone, "reference")
        mujoco_outcome = [None] * len(task.flights)
        mujoco_time = np.full(len(task.flights), np.nan)
        if len(checked):
            if task.conditions is None:
                again = fly_batch(task.starts[checked], task.duration, design, [task.params[i] for i in checked], plant="mujoco")
            else:
                again = _fly_missions(task, design, checked, "mujoco")
            for j, i in enumerate(checked):
                mujoco_outcome[i], mujoco_time[i] = again.outcome[j], again.time_to_hover[j]
        columns = {"flight": pa.array(task.flights, pa.int64()), "design": pa.array([design.name] * len(task.flights))}
        columns |= {name: task.samples[:, k] for k, name in enumerate(task.columns)}
        columns |= {
            "outcome": pa.array(result.outcome),
            "reason": pa.array([_reason(o, t, f) for o, t, f in zip(result.outcome, result.failed_at, result.final)]),
            "time_to_hover": pa.array(result.time_to_hover, from_pandas=True),  # NaN -> null
            "failed_at": pa.array(result.failed_at, from_pandas=True),
        }
        columns |= {f"largest_{name}": result.largest[:, k] for k, name in enumerate(STATE_NAMES)}
        columns |= {f"saturation_{name}": result.saturation[:, k] for k, name in enumerate(INPUT_NAMES)}
        columns |= {f"final_{name}": result.final[:, k] for k, name in enumerate(STATE_NAMES)}
        columns |= {f"initial_{name}": task.starts[:, k] for k, name in enumerate(STATE_NAMES)}
        columns |= {"mujoco_outcome": pa.array(mujoco_outcome, pa.string()),
                    "mujoco_time_to_hover": pa.array(mujoco_time, from_pandas=True)}
        if task.seeds is not None:
            columns |= {"turbulence_seed": pa.array(task.seeds[:, 0], pa.int64()), "sensor_seed": pa.array(task.seeds[:, 1], pa.int64())}
        parts.append(pa.table(columns))
    table = pa.concat_tables(parts)
    order = np.lexsort((np.repeat(np.arange(len(parts)), len(task.flights)), table["flight"].to_numpy()))
    return table.take(pa.array(order))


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


def _write(path: Path, table: pa.Table) -> None:
    """`table` as a Parquet file at `path`, whole or not at all."""
    try:
        replace_whole(path, _parquet_bytes(table), verify=_readable(table.num_rows))
    except ResultsError:
        raise
    except OSError as error:
        raise ResultsError(f"cannot write the results {path}: {error.strerror or error}") from error


def partial_directory(out: Path) -> Path:
    return out.with_name(out.name + ".partial")


def _chunk_path(directory: Path, index: int) -> Path:
    return directory / f"chunk-{index:06d}.parquet"


def _finished_chunks(directory: Path, campaign: Campaign, description: dict) -> dict[int, pa.Table]:
    """The chunks a partial directory already holds, after checking it is this campaign's."""
    key = directory / "campaign.json"
    try:
        held = json.loads(key.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise ResultsError(f"{directory} holds partial results that cannot be read ({error}); "
                           "delete it to start the campaign afresh") from None
    if held != description:
        differ = sorted(name for name in description if held.get(name) != description[name])
        raise ResultsError(f"{directory} holds partial results of another campaign (it differs in: {', '.join(differ)}); "
                           "run that campaign again to finish it, or delete the directory to start this one")
    finished = {}
    for index in range(campaign.chunks):
        path = _chunk_path(directory, index)
        if path.exists():
            try:
                finished[index] = pq.read_table(path)
            except (OSError, pa.ArrowException) as error:
                raise ResultsError(f"partial result {path} cannot be read ({error}); delete that file and run the "
                                   "campaign again to fly its chunk anew") from None
    return finished


def completed(out: Path, description: dict) -> pa.Table | None:
    """The table in `out` if it is this campaign's complete result, else None."""
    if not out.is_file():
        return None
    try:
        held = json.loads((pq.read_schema(out).metadata or {}).get(METADATA_KEY, b"null"))
    except (OSError, ValueError, pa.ArrowException):
        return None  # not a campaign's results: the file is replaced once this campaign is complete
    return pq.read_table(out) if held == description else None


def _chunk_results(tasks: list[ChunkTask], client) -> Iterator[tuple[int, pa.Table]]:
    """(chunk index, rows) as chunks finish: here, one after the other, or on a Dask client's
    workers (a task lost with its worker is run again by Dask's scheduler)."""
    if client is None:
        for task in tasks:
            yield task.index, fly_chunk(task)
        return
    from distributed import as_completed

    futures = {client.submit(fly_chunk, task, pure=False): task.index for task in tasks}
    try:
        for future in as_completed(futures):
            yield futures[future], future.result()
    finally:  # interrupted or failed: the cluster stops flying chunks nobody will write
        client.cancel(list(futures))


def run_campaign(campaign: Campaign, out: str | Path, *, client=None, progress: bool = True) -> pa.Table:
    """Fly `campaign` (resuming from ``<out>.partial`` where it stopped) and write `out`; returns
    the table. `client`: a `distributed.Client` to fly the chunks on its workers. `progress`: a
    progress bar on stderr while on a terminal (tqdm)."""
    try:
        target = check_target(out, "the results")
    except RecordingError as error:
        raise ResultsError(str(error)) from None
    description = campaign.description()
    done = completed(target, description)
    if done is not None:
        return done
    directory = partial_directory(target)
    if directory.exists():
        finished = _finished_chunks(directory, campaign, description)
    else:
        try:
            directory.mkdir()
            (directory / "campaign.json").write_text(json.dumps(description, indent=1), encoding="utf-8")
        except OSError as error:
            raise ResultsError(f"cannot keep partial results in {directory}: {error.strerror or error}") from error
        finished = {}
    tasks = list(_tasks(campaign, set(finished)))
    from tqdm import tqdm

    total = campaign.flights * len(campaign.designs)
    with tqdm(total=total, initial=sum(t.num_rows for t in finished.values()), unit="flight", disable=None if progress else True,
              desc="campaign", smoothing=0.1) as bar:
        for index, rows in _chunk_results(tasks, client):
            _write(_chunk_path(directory, index), rows)
            finished[index] = rows
            bar.update(rows.num_rows)
    table = pa.concat_tables([finished[i] for i in range(campaign.chunks)])
    table = table.replace_schema_metadata({METADATA_KEY: json.dumps(description).encode()})
    _write(target, table)
    shutil.rmtree(directory)
    return table
