"""The judged take-offs and landings of issue 24, flown and tabulated for the README.

    python scripts/landing.py [--seeds 1 2 3 4 5] [--direction RAD]

models/missions/square.toml (take off, climb to 5 m, a 20 m square at 2 m/s, land on the start
point) on the MuJoCo plant with the derived design, RTK sensors and servos, from rest on the
ground 10 m below z = 0, on models/r50-flight.toml and models/r50.toml, in calm air and in a 5 m/s
wind (blowing towards `--direction`, rad from north) with turbulence from the wind: for each model
and air the worst touchdown over the seeds (`mjheli.flights.touchdown`). tests/test_landing.py
flies the same flights (`judged_flight`) and holds them to the issue's limits.
"""

from __future__ import annotations

import argparse
import math

from mjheli.conditions.flight_conditions import Conditions, Servos, Turbulence, Wind
from mjheli.conditions.sensors import sensor_spec
from mjheli.control.mission_file import load_mission
from mjheli.control.phases import FlightPlan, planned_duration, resting_state
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.flights.touchdown import touchdown
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.params import MODEL_DIR, load_params
from mjheli.physics.state import POSITION, U_COL
from mjheli.plants.registry import make_plant

MODELS = ("r50-flight", "r50")
SQUARE = MODEL_DIR / "missions" / "square.toml"
GROUND = Conditions().height  # m below z = 0, as `mjheli fly --height`
STAY_DOWN = 3.0  # s flown beyond the plan's duration, to see it stay down
LIMITS = "<= 0.5 m/s | <= 0.3 m/s | <= 0.5 m | < 2 cm | no tip-over"


def judged_flight(model: str, wind: float, seed: int, plan: FlightPlan | None = None, wind_direction: float = 0.0) -> Trajectory:
    """`plan` (default the square mission) on the MuJoCo plant with the derived design, RTK sensors
    and servos, from rest on the ground, in a `wind` [m/s] towards `wind_direction` with turbulence."""
    params = load_params(MODEL_DIR / f"{model}.toml")
    plan = load_mission(SQUARE, GROUND) if plan is None else plan
    sensors = sensor_spec("rtk")
    conditions = Conditions(wind=Wind(wind * math.cos(wind_direction), wind * math.sin(wind_direction), 0.0),
                            turbulence=Turbulence(seed=seed) if wind else None, servos=Servos(), height=GROUND)
    start = resting_state(GROUND)
    duration = math.ceil(planned_duration(plan, start[POSITION], 0.0, GROUND, tuple(params.input_limits[U_COL]))) + STAY_DOWN
    return fly_mission(make_plant("mujoco", params), controller_for("derived", params, sensors), start, float(duration),
                       conditions=conditions, sensors=sensors, sensor_seed=seed, plan=plan)


def table(seeds=range(1, 6), direction: float = 0.0) -> str:
    """The README's table: the worst touchdown figures over `seeds` for each model and air."""
    lines = ["| model | air | touchdown, down | touchdown, across | from the start | bounce | roll / pitch on the ground |",
             "|---|---|---|---|---|---|---|", f"| limit | | {LIMITS} |"]
    for model in MODELS:
        for wind in (0.0, 5.0):
            flown = [touchdown(judged_flight(model, wind, seed, wind_direction=direction)) for seed in seeds]
            worst = {name: max(getattr(f, name) for f in flown) for name in
                     ("vertical_speed", "horizontal_speed", "position_error", "bounce", "ground_roll", "ground_pitch")}
            air = "calm" if wind == 0.0 else f"{wind:g} m/s, turbulence"
            lines.append(f"| {model}.toml | {air} | {worst['vertical_speed']:.3f} m/s | {worst['horizontal_speed']:.3f} m/s | "
                         f"{worst['position_error']:.3f} m | {100 * worst['bounce']:.2f} cm | "
                         f"{math.degrees(worst['ground_roll']):.2f} / {math.degrees(worst['ground_pitch']):.2f} deg |")
    return "\n".join(lines) + f"\n\nWorst of seeds {', '.join(map(str, seeds))} for each row."


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(1, 6)))
    parser.add_argument("--direction", type=float, default=0.0, help="the wind blows towards this heading [rad from north]")
    args = parser.parse_args(argv)
    print(table(args.seeds, args.direction))


if __name__ == "__main__":
    main()
