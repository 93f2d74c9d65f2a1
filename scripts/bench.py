"""Speed of the MuJoCo plant against a bare mj_step and the reference model, and what it spends.

    python scripts/bench.py [--steps N] [--flight SECONDS]

One run measures, on the same hover trim: a bare `mj_step` of the plant's model (no control
callback: MuJoCo's own cost), a plant step (RK4, rotor at each of the 4 stages), a plant step
with MuJoCo's Euler integrator in its place (the measured alternative, rotor once a step), a
reference-model step, one `rotor_step` call, and the real-time factor of a whole flight at
1 kHz (``step(inputs, n)``). Each figure is the best of a few repeats, to shed other load.

It then times what ``mjheli fly`` does after the flight: a closed-loop flight (`flight.fly`,
MuJoCo plant, derived design, Table 11.5 case CASE, --flight seconds), the reference model's
replay of its inputs (reported on its own: a second simulation, not logging), and the rerun
logging of both (`recording.save_recording` to a .rrd file, and `log_flight` to an in-memory
stream). The issue's target: logging adds at most 20 % to the flight's time.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import mujoco

from mjheli import ReferenceModel, trim
from mjheli.cli import DEFAULT_CASE
from mjheli.controller import HoverController
from mjheli.flight import SCENARIOS, fly, initial_state, make_plant, replay
from mjheli.helicopter import rotor_step
from mjheli.params import R50
from mjheli.plant import MujocoPlant
from mjheli.recording import log_flight, new_stream, save_recording
from mjheli.state import CONTROL_ROTOR, RATES, VELOCITY

REPEATS = 3
CASE = DEFAULT_CASE  # the `mjheli fly` default: every axis moves
LOGGING_TARGET = 0.20  # logging may add at most 20 % to a run's time (the issue)


def _best_s(action) -> float:
    """Seconds of one `action(i)` call, best of REPEATS (i = 0, 1, ...)."""
    best = float("inf")
    for i in range(REPEATS):
        start = time.perf_counter()
        action(i)
        best = min(best, time.perf_counter() - start)
    return best


def _best_us(action, count: int) -> float:
    """Microseconds per call of `action()`, best of REPEATS runs of `count` calls."""

    def calls(_: int) -> None:
        for _ in range(count):
            action()

    return _best_s(calls) / count * 1e6


def _log_in_memory(trajectory, reference_states) -> None:
    stream = new_stream()  # no sink: rerun buffers in memory
    log_flight(stream, trajectory, {"reference": reference_states})
    stream.flush()


def run_logging(flight: float = 20.0, case: int = CASE) -> dict[str, float]:
    """Wall seconds of a closed-loop flight, its reference replay and its rerun logging."""
    controller = HoverController("derived")
    plant, reference = make_plant("mujoco"), make_plant("reference")
    start_state = initial_state(SCENARIOS[case].offsets)
    flown = []
    flight_wall = _best_s(lambda _: flown.append(fly(plant, controller, start_state, duration=flight, scenario=case)))
    trajectory = flown[-1]
    replayed = []
    replay_wall = _best_s(lambda _: replayed.append(replay(reference, trajectory)))
    reference_states = replayed[-1]
    with tempfile.TemporaryDirectory() as folder:
        paths = [Path(folder) / f"bench{i}.rrd" for i in range(REPEATS)]
        save_wall = _best_s(lambda i: save_recording(trajectory, {"reference": reference_states}, paths[i]))
        rrd_bytes = paths[0].stat().st_size
    memory_wall = _best_s(lambda _: _log_in_memory(trajectory, reference_states))
    return {
        "logging_case": case,
        "logging_samples": len(trajectory.time),
        "closed_loop_flight_wall_s": flight_wall,
        "closed_loop_real_time_factor": flight / flight_wall,
        "reference_replay_wall_s": replay_wall,
        "replay_share_of_flight": replay_wall / flight_wall,
        "save_recording_wall_s": save_wall,
        "log_in_memory_wall_s": memory_wall,
        "recording_bytes": rrd_bytes,
        "logging_share_of_flight": save_wall / flight_wall,
        "in_memory_logging_share_of_flight": memory_wall / flight_wall,
    }


def run(steps: int = 3000, flight: float = 20.0, case: int = CASE) -> dict[str, float]:
    """The timings in microseconds per call, their ratios, the flight's real-time factor and the
    logging overhead of `run_logging` (a closed-loop flight of `flight` s from Table 11.5 `case`)."""
    if steps < 3 or not (math.isfinite(flight) and flight > 0.0):
        raise ValueError(f"need steps >= 3 and a positive finite flight, got steps={steps}, flight={flight}")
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
        **run_logging(flight, case),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="calls per timing, at least 3 (default 3000)")
    parser.add_argument("--flight", type=float, default=20.0,
                        help="flight length for the real-time factor and the logging overhead [s] (default 20)")
    parser.add_argument("--case", type=int, choices=sorted(SCENARIOS), default=CASE,
                        help=f"Table 11.5 case of the logged flight (default {CASE})")
    args = parser.parse_args(argv)
    if args.steps < 3:
        parser.error(f"--steps must be at least 3, got {args.steps}")
    if not (math.isfinite(args.flight) and args.flight > 0.0):
        parser.error(f"--flight must be positive and finite, got {args.flight}")
    r = run(args.steps, args.flight, args.case)
    print(f"bare mj_step (no callback)   {r['bare_mj_step_us']:8.1f} us")
    print(f"plant step (RK4, 4 rotors)   {r['plant_step_us']:8.1f} us   {r['plant_over_bare']:.1f} x bare")
    print(f"plant step, Euler (1 rotor)  {r['plant_euler_step_us']:8.1f} us")
    print(f"reference step (RK4)         {r['reference_step_us']:8.1f} us   plant / reference {r['plant_over_reference']:.2f}")
    print(f"rotor_step                   {r['rotor_step_us']:8.1f} us   4 calls = {r['rotor_share_of_plant_step']:.0%} of a plant step")
    print(
        f"{format(r['flight_s'], 'g') + ' s flight at 1 kHz':<29}{r['flight_wall_s']:8.2f} s wall   "
        f"real-time factor {r['real_time_factor']:.1f} (target 100)"
    )
    print(
        f"{'closed loop, case ' + str(r['logging_case']):<29}{r['closed_loop_flight_wall_s']:8.2f} s wall   "
        f"real-time factor {r['closed_loop_real_time_factor']:.1f} ({r['logging_samples']} samples)"
    )
    print(
        f"reference replay (no logging){r['reference_replay_wall_s']:8.2f} s wall   "
        f"{r['replay_share_of_flight']:.0%} of the flight"
    )
    print(
        f"save_recording (.rrd file)   {r['save_recording_wall_s']:8.3f} s wall   "
        f"{r['recording_bytes'] / 1e6:.1f} MB"
    )
    print(f"log_flight (in memory)       {r['log_in_memory_wall_s']:8.3f} s wall")
    share, verdict = r["logging_share_of_flight"], "within" if r["logging_share_of_flight"] <= LOGGING_TARGET else "OVER"
    print(
        f"logging overhead             {share:8.1%}  of the flight (target <= {LOGGING_TARGET:.0%}: {verdict}); "
        f"in memory {r['in_memory_logging_share_of_flight']:.1%}"
    )


if __name__ == "__main__":
    main()
