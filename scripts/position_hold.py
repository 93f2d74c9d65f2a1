"""Position hold and a square in real conditions, with an RTK-grade and a standalone GPS.

    python scripts/position_hold.py [--params FILE.toml] [--duration 60] [--seed 1] [--figure PATH]

Flies, on the MuJoCo plant with the derived design, realistic IMU, compass and servos, in a 5 m/s
steady wind with moderate Dryden turbulence: a hold of the start point, and a 20 m square at 2 m/s,
each with the `rtk` and the `standalone` sensor presets (models/sensors/). Prints the 95th
percentile and the largest horizontal error of the true position against the point or the path
(the hold error, the cross-track error), and with --figure draws the flown squares.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mjheli.conditions.flight_conditions import Conditions, Servos, Turbulence, Wind
from mjheli.conditions.sensors import sensor_spec
from mjheli.control.guidance import Waypoints, path_error
from mjheli.control.trim import trim
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.physics.params import R50, load_params
from mjheli.plants.mujoco import MujocoPlant

CONDITIONS = Conditions(wind=Wind(5.0, 0.0, 0.0), turbulence=Turbulence("moderate", seed=1), servos=Servos())
GPS = ("rtk", "standalone")
TASKS = {"hold": Waypoints.hold((0.0, 0.0, 0.0)), "square": Waypoints.square(20.0, (0.0, 0.0, 0.0), speed=2.0)}


def run(params=R50, duration: float = 60.0, seed: int = 1) -> dict[tuple[str, str], tuple[float, float, np.ndarray]]:
    """{(task, gps): (95th percentile [m], largest [m], true positions)} of every flight."""
    start = trim(params).state
    results = {}
    for task, waypoints in TASKS.items():
        for gps in GPS:
            sensors = sensor_spec(gps)
            flight = fly_mission(MujocoPlant(params), controller_for("derived", params, sensors), start, duration,
                                 conditions=CONDITIONS, sensors=sensors, sensor_seed=seed, waypoints=waypoints)
            error = path_error(flight.state[:, :3], waypoints.points)
            results[task, gps] = (float(np.percentile(error, 95)), float(error.max()), flight.state[:, :3])
    return results


def table(results) -> str:
    """The markdown table of `run`'s results."""
    lines = ["| task | GPS | 95th percentile | largest | target |", "|---|---|---|---|---|"]
    targets = {"hold": "hold error < 1 m", "square": "cross-track error < 2 m"}
    for (task, gps), (p95, largest, _) in results.items():
        met = "" if gps != "rtk" else (" (met)" if p95 < (1.0 if task == "hold" else 2.0) else " (missed)")
        lines.append(f"| {task} | {gps} | {p95:.2f} m | {largest:.2f} m | {targets[task]}{met} |")
    return "\n".join(lines)


def figure(results, path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(6, 6), layout="constrained")
    square = TASKS["square"].points
    axis.plot(square[:, 1], square[:, 0], "k--", label="path")
    for gps in GPS:
        positions = results["square", gps][2]
        axis.plot(positions[:, 1], positions[:, 0], label=f"flown, {gps} GPS")
    axis.set_xlabel("east [m]")
    axis.set_ylabel("north [m]")
    axis.set_aspect("equal")
    axis.grid(True, alpha=0.3)
    axis.legend()
    axis.set_title("20 m square at 2 m/s: 5 m/s wind, moderate turbulence")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=None, help="the helicopter (default: the report's R-50)")
    parser.add_argument("--duration", type=float, default=60.0, help="seconds per flight (default 60)")
    parser.add_argument("--seed", type=int, default=1, help="sensor seed (default 1)")
    parser.add_argument("--figure", type=Path, default=None, help="draw the flown squares there")
    args = parser.parse_args(argv)
    results = run(R50 if args.params is None else load_params(args.params), args.duration, args.seed)
    print(table(results))
    if args.figure is not None:
        print(figure(results, args.figure))


if __name__ == "__main__":
    main()
