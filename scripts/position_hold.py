"""Position hold, a half turn and a square in wind and turbulence: the judged table of the README.

    python scripts/position_hold.py [--seeds 1-5] [--duration 60] [--plant mujoco] [--jobs 2] [--figure PATH]

Each task is flown on the helicopter with drag (models/r50-flight.toml) and on the report's model
(models/r50.toml), with the derived design made for that file, the IMU, compass and servos of the
sensor presets (models/sensors/), in a steady wind of W m/s from the south with Dryden turbulence
of the intensity MIL-F-8785C ties to that wind, for `--duration` seconds, once per seed (the seed of
the gusts and of the sensors). A flight's figure is the 95th percentile of the horizontal distance
of the TRUE position from the point (a hold) or from the path (a square: the cross-track error);
the table gives the median and the worst over the seeds, so that one lucky seed does not make a
figure. A flight that ends on the ground or diverges is a crash, named with its time.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import math
import signal
import sys
import warnings
from pathlib import Path

import numpy as np

from mjheli.cli import duration_argument, figure_argument, job_count, seed_range
from mjheli.conditions.flight_conditions import Conditions, Servos, Turbulence, Wind
from mjheli.conditions.sensors import sensor_spec
from mjheli.control.guidance import Waypoints, path_error
from mjheli.control.trim import trim
from mjheli.errors import MjheliError
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.physics.params import MODEL_DIR, load_params
from mjheli.plants.registry import PLANTS, make_plant

MODELS = {"r50-flight": MODEL_DIR / "r50-flight.toml", "r50": MODEL_DIR / "r50.toml"}
ORIGIN = (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class Task:
    name: str
    wind: float  # m/s, from the south at 20 ft
    waypoints: Waypoints
    gps: tuple[str, ...]  # the presets it is judged with; the first has the target
    target: float  # m, 95th percentile with the first GPS


TASKS = (
    Task("hold a point, W = 8 m/s", 8.0, Waypoints.hold(ORIGIN), ("rtk", "standalone"), 0.30),
    Task("hold, heading change of pi at t = 10 s, W = 8 m/s", 8.0, Waypoints.hold(ORIGIN, heading=math.pi, turn_time=10.0),
         ("rtk",), 0.5),
    Task("40 m square at 3 m/s, W = 8 m/s, cross-track", 8.0, Waypoints.square(40.0, ORIGIN, speed=3.0), ("rtk", "standalone"),
         0.8),
    Task("40 m square at 3 m/s, W = 15 m/s, cross-track", 15.0, Waypoints.square(40.0, ORIGIN, speed=3.0), ("rtk",), 1.5),
)


@dataclasses.dataclass(frozen=True)
class Flight:
    task: str
    model: str
    gps: str
    seed: int
    p95: float  # m; nan for a crash
    crash: str  # "" or what ended the flight
    positions: np.ndarray | None  # (N, 3) true NED positions; None for a crash


def fly_one(task: Task, model: str, gps: str, seed: int, duration: float, plant: str) -> Flight:
    params = load_params(MODELS[model])
    sensors = sensor_spec(gps)
    conditions = Conditions(wind=Wind(task.wind, 0.0, 0.0), turbulence=Turbulence(seed=seed), servos=Servos())
    try:
        flight = fly_mission(make_plant(plant, params), controller_for("derived", params, sensors), trim(params).state, duration,
                             conditions=conditions, sensors=sensors, sensor_seed=seed, waypoints=task.waypoints)
    except MjheliError as error:
        return Flight(task.name, model, gps, seed, math.nan, f"crash at t = {getattr(error, 'time', math.nan):.1f} s", None)
    error = path_error(flight.state[:, :3], task.waypoints.points)
    return Flight(task.name, model, gps, seed, float(np.percentile(error, 95)), "", flight.state[:, :3])


def run(seeds=range(1, 6), duration: float = 60.0, plant: str = "mujoco", jobs: int = 2) -> list[Flight]:
    """Every task, model, GPS and seed, flown on `jobs` processes."""
    cases = [(task, model, gps, seed, duration, plant) for task in TASKS for model in MODELS for gps in task.gps for seed in seeds]
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs, initializer=signal.signal,
                                                initargs=(signal.SIGINT, signal.SIG_IGN)) as pool:  # Ctrl-C: main's to answer
        try:
            return list(pool.map(_fly_case, cases))
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _fly_case(case) -> Flight:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the conditions are consistent: a warning here is a fault of the script
        return fly_one(*case)


def _figure(flights: list[Flight]) -> str:
    """'median (worst)' of the seeds' 95th percentiles, or the crashes."""
    crashes = [f for f in flights if f.crash]
    if crashes:
        return f"{len(crashes)} of {len(flights)} crashed ({crashes[0].crash}, seed {crashes[0].seed})"
    values = [f.p95 for f in flights]
    return f"{np.median(values):.2f} m ({max(values):.2f} m)"


def table(flights: list[Flight]) -> str:
    """The markdown table: per task and GPS, the median and the worst of the seeds on each model."""
    seeds = sorted({f.seed for f in flights})
    lines = [f"| task | GPS | target | r50-flight.toml: median (worst) of seeds {seeds[0]}-{seeds[-1]} | r50.toml: median (worst) |",
             "|---|---|---|---|---|"]
    for task in TASKS:
        for gps in task.gps:
            cells = []
            for model in MODELS:
                cells.append(_figure([f for f in flights if f.task == task.name and f.model == model and f.gps == gps]))
            target = f"<= {task.target:g} m" if gps == task.gps[0] else "report it"
            lines.append(f"| {task.name} | {gps} | {target} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def figure(flights: list[Flight], path: str | Path) -> Path:
    """The 8 m/s square flown by the helicopter with drag on the first seed, with each GPS."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    square = TASKS[2]
    first = min(f.seed for f in flights)
    figure, axis = plt.subplots(figsize=(6, 6), layout="constrained")
    axis.plot(square.waypoints.points[:, 1], square.waypoints.points[:, 0], "k--", label="path")
    for flight in flights:
        if flight.task == square.name and flight.model == "r50-flight" and flight.seed == first and flight.positions is not None:
            axis.plot(flight.positions[:, 1], flight.positions[:, 0], label=f"flown, {flight.gps} GPS")
    axis.set_xlabel("east [m]")
    axis.set_ylabel("north [m]")
    axis.set_aspect("equal")
    axis.grid(True, alpha=0.3)
    axis.legend()
    axis.set_title(f"r50-flight.toml, 40 m square at 3 m/s in an 8 m/s wind, seed {first}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seed_range, default=range(1, 6), help="seeds, FIRST-LAST (default 1-5)")
    parser.add_argument("--duration", type=duration_argument, default=60.0, help="seconds per flight (default 60)")
    parser.add_argument("--plant", choices=tuple(PLANTS), default="mujoco",
                        help="the plant flown (default mujoco; reference for the cross-check)")
    parser.add_argument("--jobs", type=job_count, default=2, help="processes (default 2)")
    parser.add_argument("--figure", type=figure_argument, default=None, help="draw the flown 8 m/s squares there")
    args = parser.parse_args(argv)
    try:
        flights = run(args.seeds, args.duration, args.plant, args.jobs)
    except KeyboardInterrupt:
        print("position_hold.py: interrupted; nothing written", file=sys.stderr)
        raise SystemExit(130) from None
    print(table(flights))
    if args.figure is not None:
        print(figure(flights, args.figure))


if __name__ == "__main__":
    main()
