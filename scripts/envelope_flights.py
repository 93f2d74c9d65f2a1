"""The judged flights of issue 25 across the envelope, flown and tabulated for the README.

    python scripts/envelope_flights.py [--seeds 1 2 3] [--direction RAD] [--designs scheduled derived]

On the MuJoCo plant with models/r50-flight.toml, from hover 10 m over the ground, heading along the
course (`Waypoints.face_course`): (a) the speed sweep, a straight 400 m line north at up to 15 m/s
(the guidance's jerk-limited profile: 0 -> 15 m/s -> 0 at 2 m/s^2), and (b) a 200 m square at 10
m/s, each with ideal and RTK sensors, in calm air and in a 5 m/s wind (blowing towards
`--direction`, rad from north) with turbulence from the wind, seeds 1-3 (calm air with ideal
sensors has no randomness: one flight). Per design, flight, sensors and air, the worst over the
seeds of: the cross-track error's 95th percentile (`path_error`), that of the speed error (the
velocity along the nearest leg less the reference's speed), whether it crashed, and the share of
samples with an input at its limit.
tests/test_scheduled.py flies the same flights (`judged`) and holds the scheduled design to
the issue's limits.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time
from typing import NamedTuple

import numpy as np

from mjheli.conditions.flight_conditions import Conditions, Turbulence, Wind
from mjheli.conditions.sensors import SensorSpec, sensor_spec
from mjheli.control.guidance import Guidance, Waypoints, path_error
from mjheli.errors import MjheliError
from mjheli.flights.flight import initial_state
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.frames import body_to_earth, rotate
from mjheli.physics.params import MODEL_DIR, load_params
from mjheli.physics.state import EULER, POSITION, VELOCITY
from mjheli.plants.registry import make_plant

MODEL = "r50-flight"
SWEEP_LENGTH, SWEEP_SPEED = 400.0, 15.0  # m, m/s: 2 x 64 m of speeding up and slowing down, 18 s at 15 m/s
SQUARE_SIDE, SQUARE_SPEED = 200.0, 10.0  # m, m/s
SETTLE = 5.0  # s flown beyond the reference's end
WIND = 5.0  # m/s
LIMITS = {"sweep": (1.0, 0.5), "square": (2.0, math.inf)}  # the cross-track and speed-error p95 [m, m/s]


class Judged(NamedTuple):
    cross_track: float  # m, 95th percentile
    speed_error: float  # m/s, 95th percentile of |along-leg speed - reference speed|
    saturated: float  # share of the samples with an input at its limit
    crashed: str | None  # the error that ended the flight, or None
    seconds: float  # wall time of the flight


def path(flight: str) -> Waypoints:
    """The judged flight's path from the origin: "sweep" or "square"."""
    if flight == "sweep":
        return Waypoints([[SWEEP_LENGTH, 0.0, 0.0]], speed=SWEEP_SPEED, face_course=True)
    return Waypoints.square(SQUARE_SIDE, (0.0, 0.0, 0.0), speed=SQUARE_SPEED, face_course=True)


def conditions(wind: float, seed: int, direction: float) -> Conditions:
    return Conditions(wind=Wind(wind * math.cos(direction), wind * math.sin(direction), 0.0),
                      turbulence=Turbulence(seed=seed) if wind else None)


def judged_flight(design: str, flight: str, sensors: str, wind: float, seed: int, direction: float = 0.0,
                  waypoints: Waypoints | None = None) -> Trajectory:
    """One judged flight (`path(flight)` unless `waypoints` are given) with `design`, `sensors`
    ("ideal" or a sensor file's name) and `wind` [m/s] towards `direction` [rad]; a crash raises."""
    params = load_params(MODEL_DIR / f"{MODEL}.toml")
    waypoints = path(flight) if waypoints is None else waypoints
    spec = SensorSpec() if sensors == "ideal" else sensor_spec(sensors)
    duration = math.ceil(Guidance(waypoints, np.zeros(3), 0.0).path_duration + SETTLE)
    return fly_mission(make_plant("mujoco", params), controller_for(design, params, spec), initial_state({}, params),
                       float(duration), conditions=conditions(wind, seed, direction), sensors=spec, sensor_seed=seed,
                       waypoints=waypoints)


def errors(trajectory: Trajectory, waypoints: Waypoints) -> tuple[np.ndarray, np.ndarray]:
    """(cross-track error [m], speed error [m/s]) of each sample: the distance to the path, and the
    NED velocity along the leg nearest to the position less the reference's speed."""
    positions = trajectory.state[:, POSITION]
    guidance = Guidance(waypoints, trajectory.state[0, POSITION], float(trajectory.state[0, EULER][2]))
    points = np.vstack([trajectory.state[0, POSITION], waypoints.points])
    legs = [(start, end) for start, end in itertools.pairwise(points) if np.linalg.norm(end - start) > 0.0]
    distances = np.column_stack([path_error(positions, np.array(leg)) for leg in legs])
    nearest = np.argmin(distances, axis=1)
    directions = np.array([(end - start) / np.linalg.norm(end - start) for start, end in legs])[nearest]
    velocity = np.array([rotate(body_to_earth(*map(float, s[EULER])), *map(float, s[VELOCITY])) for s in trajectory.state])
    asked = np.array([np.linalg.norm(guidance.reference(t).velocity) for t in trajectory.time])
    return distances.min(axis=1), np.sum(velocity * directions, axis=1) - asked


def judged(design: str, flight: str, sensors: str, wind: float, seed: int, direction: float = 0.0) -> Judged:
    """The figures of one judged flight; a crash (any MjheliError while flying) is named, not raised."""
    started = time.perf_counter()
    try:
        trajectory = judged_flight(design, flight, sensors, wind, seed, direction)
    except MjheliError as error:
        return Judged(math.inf, math.inf, math.nan, f"{type(error).__name__}: {error}", time.perf_counter() - started)
    cross, speed = errors(trajectory, path(flight))
    saturated = float(np.mean(np.any(trajectory.applied != trajectory.commanded, axis=1)))
    return Judged(float(np.percentile(cross, 95)), float(np.percentile(np.abs(speed), 95)), saturated, None,
                  time.perf_counter() - started)


def table(seeds=(1, 2, 3), direction: float = 0.0, designs=("scheduled", "derived")) -> str:
    """The README's table: per flight, sensors, air and design, the worst of `seeds`."""
    lines = ["| flight | sensors | air | design | cross-track p95 | speed error p95 | crashed | saturated | s per flight |",
             "|---|---|---|---|---|---|---|---|---|"]
    for flight in ("sweep", "square"):
        cross_limit, speed_limit = LIMITS[flight]
        speed_text = "" if math.isinf(speed_limit) else f"<= {speed_limit:g} m/s"
        lines.append(f"| {flight} | | | limit | <= {cross_limit:g} m | {speed_text} | no | | |")
        for sensors in ("ideal", "rtk"):
            for wind in (0.0, WIND):
                flown_seeds = seeds if wind or sensors != "ideal" else seeds[:1]
                for design in designs:
                    runs = [judged(design, flight, sensors, wind, seed, direction) for seed in flown_seeds]
                    crashes = [run.crashed for run in runs if run.crashed]
                    air = "calm" if wind == 0.0 else f"{wind:g} m/s, turbulence"
                    lines.append(f"| {flight} | {sensors} | {air} | {design} | {max(r.cross_track for r in runs):.3f} m | "
                                 f"{max(r.speed_error for r in runs):.3f} m/s | {'yes' if crashes else 'no'} | "
                                 f"{100 * max(r.saturated for r in runs):.1f} % | {np.mean([r.seconds for r in runs]):.0f} |")
    label = f"seeds {', '.join(map(str, seeds))}" if len(seeds) > 1 else f"seed {seeds[0]}"
    return "\n".join(lines) + (f"\n\nWorst of {label} for each row (calm air with ideal sensors: one flight, it has no "
                               f"randomness); the wind blows towards {direction:g} rad from north.")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--direction", type=float, default=0.0, help="the wind blows towards this heading [rad from north]")
    parser.add_argument("--designs", nargs="+", default=["scheduled", "derived"])
    args = parser.parse_args(argv)
    print(table(tuple(args.seeds), args.direction, tuple(args.designs)))


if __name__ == "__main__":
    main()
