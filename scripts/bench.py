"""Speed of the MuJoCo plant against a bare mj_step and the reference model, and what it spends.

    python scripts/bench.py [--steps N] [--flight SECONDS]

One run measures, on the same hover trim: a bare `mj_step` of the plant's model (no control
callback: MuJoCo's own cost), a plant step (RK4, rotor at each of the 4 stages), a plant step
with MuJoCo's Euler integrator in its place (the measured alternative, rotor once a step), a
reference-model step, one `rotor_step` call, and the real-time factor of a whole flight at
1 kHz (``step(inputs, n)``). Each figure is the best of a few repeats, to shed other load.
"""

from __future__ import annotations

import argparse
import time

import mujoco

from mjheli import ReferenceModel, trim
from mjheli.helicopter import rotor_step
from mjheli.params import R50
from mjheli.plant import MujocoPlant
from mjheli.state import CONTROL_ROTOR, RATES, VELOCITY

REPEATS = 3


def _best_us(action, count: int) -> float:
    """Microseconds per call of `action()`, best of REPEATS runs of `count` calls."""
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        for _ in range(count):
            action()
        best = min(best, (time.perf_counter() - start) / count)
    return best * 1e6


def run(steps: int = 3000, flight: float = 20.0) -> dict[str, float]:
    """The timings in microseconds per call, their ratios and the flight's real-time factor."""
    hover = trim()
    inputs = hover.inputs.tolist()

    plant = MujocoPlant()
    plant.reset(hover.state)
    model, data = plant.model, plant.data
    bare = _best_us(lambda: mujoco.mj_step(model, data), steps)  # no callback installed outside step()

    plant.reset(hover.state)
    plant_step = _best_us(lambda: plant.step(inputs), steps)

    euler = MujocoPlant()
    euler.model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    euler.reset(hover.state)
    euler_step = _best_us(lambda: euler.step(inputs), steps)

    reference = ReferenceModel()
    reference.reset(hover.state)
    reference_step = _best_us(lambda: reference.step(inputs), steps // 3)

    s = hover.state.tolist()
    body = (*s[VELOCITY], *s[RATES])
    rotor = _best_us(lambda: rotor_step(R50, body, s[CONTROL_ROTOR], inputs), steps)

    n = round(flight / plant.timestep)
    plant.reset(hover.state)
    start = time.perf_counter()
    plant.step(inputs, n)
    flight_wall = time.perf_counter() - start

    return {
        "bare_mj_step_us": bare,
        "plant_step_us": plant_step,
        "plant_euler_step_us": euler_step,
        "reference_step_us": reference_step,
        "rotor_step_us": rotor,
        "plant_over_bare": plant_step / bare,
        "plant_over_reference": plant_step / reference_step,
        "rotor_share_of_plant_step": 4 * rotor / plant_step,
        "flight_s": flight,
        "flight_wall_s": flight_wall,
        "real_time_factor": flight / flight_wall,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="calls per timing (default 3000)")
    parser.add_argument("--flight", type=float, default=20.0, help="flight length for the real-time factor [s]")
    args = parser.parse_args(argv)
    r = run(args.steps, args.flight)
    print(f"bare mj_step (no callback)   {r['bare_mj_step_us']:8.1f} us")
    print(f"plant step (RK4, 4 rotors)   {r['plant_step_us']:8.1f} us   {r['plant_over_bare']:.1f} x bare")
    print(f"plant step, Euler (1 rotor)  {r['plant_euler_step_us']:8.1f} us")
    print(f"reference step (RK4)         {r['reference_step_us']:8.1f} us   plant / reference {r['plant_over_reference']:.2f}")
    print(f"rotor_step                   {r['rotor_step_us']:8.1f} us   4 calls = {r['rotor_share_of_plant_step']:.0%} of a plant step")
    print(
        f"{r['flight_s']:g} s flight at 1 kHz          {r['flight_wall_s']:8.2f} s wall   "
        f"real-time factor {r['real_time_factor']:.1f} (target 100)"
    )


if __name__ == "__main__":
    main()
