"""Tune mjheli.control.pid's cascaded PID on the hover linearisation and fly Table 11.5 with it.

The procedure (the module docstring of mjheli.control.pid says why):
1. each rate loop (p <- u_lat, q <- u_long, r <- u_ped) and the vertical-speed loop (w <- u_col):
   G = the linearisation's response of that state to that input (python-control);
   Kp = 1 / |G(j w_c)| at the loop's crossover w_c, Ki = Kp w_c / 5 (the PI zero a factor 5 below),
   FF = 1 / |G(j w_a)| at the attitude bandwidth w_a (the input that gives the wanted rate there);
2. the attitude loop's P = w_a = w_c / 4, the heading loop's = w_yaw / 4;
3. the velocity loop's P = w_v / g with w_v = w_a / 4 (u' = -g theta), Ki = Kp w_v / 5;
4. check: each loop's phase margin with the 20 ms zero-order hold (discrete, python-control), then
   the ten cases of Table 11.5 on the reference plant (and with --mujoco on MuJoCo).

    python scripts/tune_pid.py [--mujoco]
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import control
import numpy as np

from mjheli.control.linear import linearise
from mjheli.control.pid import SAMPLE_TIME, CascadedPID, PIDTuning
from mjheli.errors import MjheliError
from mjheli.flights.flight import SCENARIOS, fly, initial_state, time_to_hover
from mjheli.physics.params import R50
from mjheli.plants.registry import make_plant

RATE_CROSSOVER = 8.0  # rad/s, roll and pitch rate loops: below the flybar/rotor modes (-10 +- 3.7j, -13.5 rad/s)
YAW_CROSSOVER = 5.0  # rad/s, the yaw-rate loop
VERTICAL_CROSSOVER = 2.0  # rad/s, the vertical-speed loop
CASCADE_FACTOR = 4.0  # each loop this much slower than the one inside it
INTEGRAL_FACTOR = 5.0  # the PI zero this far below the crossover
LOOPS = {"roll_rate": ("p", 0, RATE_CROSSOVER), "pitch_rate": ("q", 1, RATE_CROSSOVER),
         "vertical_speed": ("w", 2, VERTICAL_CROSSOVER), "yaw_rate": ("r", 3, YAW_CROSSOVER)}


def responses(params=R50) -> dict[str, control.StateSpace]:
    """Per loop of LOOPS, the linearisation's single-input single-output response of its state to its input."""
    model = linearise(params)
    plant = control.ss(model.A, model.B, np.eye(len(model.state_names)), 0.0)
    return {loop: plant[model.index(state), column] for loop, (state, column, _) in LOOPS.items()}


def tuned(params=R50) -> PIDTuning:
    """PIDTuning from the procedure of this module's docstring; limits keep PIDTuning's defaults."""
    defaults, plants = PIDTuning(), responses(params)
    attitude_bandwidth = RATE_CROSSOVER / CASCADE_FACTOR
    velocity_bandwidth = attitude_bandwidth / CASCADE_FACTOR
    gains = {}
    for loop, (_, _, crossover) in LOOPS.items():
        kp = 1.0 / float(abs(control.evalfr(plants[loop], 1j * crossover)))
        ff = 0.0 if loop == "vertical_speed" else 1.0 / float(abs(control.evalfr(plants[loop], 1j * attitude_bandwidth)))
        gains[loop] = dataclasses.replace(getattr(defaults, loop), kp=round(kp, 4), ki=round(kp * crossover / INTEGRAL_FACTOR, 4),
                                          ff=round(ff, 4))
    velocity_p = velocity_bandwidth / params.g
    gains["velocity"] = dataclasses.replace(defaults.velocity, kp=round(velocity_p, 4),
                                            ki=round(velocity_p * velocity_bandwidth / INTEGRAL_FACTOR, 4))
    return dataclasses.replace(defaults, angle_p=attitude_bandwidth, heading_p=YAW_CROSSOVER / CASCADE_FACTOR, **gains)


def phase_margins(tuning: PIDTuning, params=R50) -> dict[str, tuple[float, float]]:
    """Per loop of LOOPS: (phase margin [deg], crossover [rad/s]) of the PI loop on the plant held over
    20 ms (zero-order hold), at the last frequency below Nyquist where |L| falls through 1. A sweep,
    not control.stability_margins, which mistakes these open-loop unstable plants' crossings."""
    frequencies = np.geomspace(0.1, math.pi / SAMPLE_TIME, 4000)  # rad/s
    z = np.exp(1j * frequencies * SAMPLE_TIME)
    margins = {}
    for loop, plant in responses(params).items():
        gains = getattr(tuning, loop)
        sign = -1.0 if loop == "vertical_speed" else 1.0  # u_col acts against w (w' = -127 u_col): negative feedback
        held = control.c2d(plant, SAMPLE_TIME, "zoh")
        # kp + ki dt z / (z - 1): the integral as CascadedPID sums it, this sample's error included
        open_loop = sign * (gains.kp + gains.ki * SAMPLE_TIME * z / (z - 1.0)) * held(z)
        crossing = np.flatnonzero((np.abs(open_loop[:-1]) >= 1.0) & (np.abs(open_loop[1:]) < 1.0))[-1]
        phase = np.degrees(np.angle(open_loop[crossing]))  # in (-180, 180]
        margins[loop] = (float(180.0 + phase), float(frequencies[crossing]))
    return margins


def table_times(tuning: PIDTuning, plant_name: str, params=R50, duration: float = 30.0) -> dict[int, float | str | None]:
    """Per case of Table 11.5: the time to hover [s], None if not in hover at the end, or the error's class name."""
    times = {}
    for case, scenario in SCENARIOS.items():
        try:
            trajectory = fly(make_plant(plant_name, params), CascadedPID(params, tuning), initial_state(scenario.offsets, params), duration)
            times[case] = time_to_hover(trajectory)
        except MjheliError as error:
            times[case] = type(error).__name__
    return times


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mujoco", action="store_true", help="fly Table 11.5 on the MuJoCo plant too")
    args = parser.parse_args(argv)
    tuning = tuned()
    print(tuning)
    for loop, (phase, crossover) in phase_margins(tuning).items():
        print(f"{loop}: phase margin {phase:.1f} deg at {crossover:.2f} rad/s")
    for plant in ("reference", "mujoco") if args.mujoco else ("reference",):
        times = table_times(tuning, plant)
        text = ", ".join(f"{case}: {'-' if t is None else t if isinstance(t, str) else f'{t:.2f}'}" for case, t in times.items())
        recovered = sum(isinstance(t, float) for t in times.values())
        print(f"{plant}: {recovered}/10 in hover; times to hover [s] {text}")


if __name__ == "__main__":
    main()
