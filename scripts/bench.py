"""Speed of the plants, the compiled flights and the batches, as ratios to a bare mj_step.

    python scripts/bench.py [--steps N] [--flight SECONDS] [--batch N] [--batch-seconds S]

Everything is timed in one run on the same machine and reported per 1 ms physics step as a ratio
to the baseline: a bare RK4 `mj_step` of the plant's own model with no control callback, run in
C (`mj_step(model, data, nstep)`). Each measurement alternates with the baseline, REPEATS times,
and each side keeps its best, so that a machine whose speed drifts during the run (a shared or
throttled one) still gives a fair ratio. The targets are those of the compiled-physics issue:

    MuJoCo plant step, Python callback (compiled rotor)         <= 2.5 x bare
    MuJoCo plant step, native callback                          <= 1.3 x bare
    reference model closed-loop flight, per step                <= 0.15 x bare
    batch of --batch flights (reference model), per flight-step <= 0.10 x bare, all cores
    MuJoCo batch of --batch flights, per flight-step            <= 0.7 x bare, all cores
    vector env of 1024 episodes (mjheli/Hover-v0), per env-step  <= 2 x bare (an env-step is 20 physics steps)

and, for a controller of one's own (`mjheli.control.interface.Controller`) flown on the reference
model through the Python loop, the loop's own overhead (its wall time less the plant's physics
steps and the controller's own code, each timed alone) over the plant's physics time: at most 1.

It also times what `mjheli fly` does around the flight: the reference replay of its inputs and
the rerun logging (target: at most 20 % of the flight), and how long `mjheli fly` takes to start
flying in a fresh process (target: 2 s with the compiled kernels in their cache), and the wall
time of a campaign of --campaign flights of 30 s on the default envelope (`mjheli campaign`'s
defaults: Sobol starts, 1 % cross-checked on the MuJoCo plant), extrapolated to 10,000 flights
(target: 5 minutes on this machine; a campaign is linear in its flights).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium
import mujoco
import numpy as np

import mjheli.envs  # noqa: F401  registers mjheli/Hover-v0
from mjheli import R50, MujocoPlant, ReferenceModel, trim
from mjheli.campaigns.campaign import Campaign, run_campaign
from mjheli.cli import DEFAULT_CASE
from mjheli.control.controller import HoverController
from mjheli.envs.task import to_actions
from mjheli.flights.batch import fly_batch
from mjheli.flights.flight import SCENARIOS, fly, fly_controller, initial_state, make_plant, replay
from mjheli.recording.flight_recording import log_flight, new_stream, save_recording

REPEATS = 5
CASE = DEFAULT_CASE  # the `mjheli fly` default: every axis moves
TARGETS = {  # ratio to a bare mj_step, per physics step (per flight-step for the batches)
    "plant_python_callback": 2.5,
    "plant_native_callback": 1.3,
    "reference_closed_loop": 0.15,
    "batch": 0.10,
    "mujoco_batch": 0.7,
    "vector_env": 2.0,
}
LOOP_OVERHEAD_TARGET = 1.0  # a Python controller's loop may cost at most the plant's own physics time
VECTOR_ENVS = 1024
LOGGING_TARGET = 0.20  # logging may add at most 20 % to a run's time
STARTUP_TARGET_S = 2.0
CAMPAIGN_FLIGHTS = 10_000  # the campaign issue's 10,000 flights of 30 s ...
CAMPAIGN_TARGET_S = 300.0  # ... in at most 5 minutes of wall time


def _best_s(action) -> float:
    """Seconds of one `action(i)` call, best of REPEATS (i = 0, 1, ...)."""
    best = float("inf")
    for i in range(REPEATS):
        start = time.perf_counter()
        action(i)
        best = min(best, time.perf_counter() - start)
    return best


class Baseline:
    """A bare RK4 mj_step of the plant's model in C, no control callback installed."""

    def __init__(self, steps: int):
        self.steps = steps
        self.plant = MujocoPlant()
        self.plant.reset(trim().state)
        self.best_us = float("inf")

    def __call__(self) -> float:
        installed = mujoco.get_mjcb_control()
        mujoco.set_mjcb_control(None)
        try:
            start = time.perf_counter()
            mujoco.mj_step(self.plant.model, self.plant.data, self.steps)
            us = (time.perf_counter() - start) / self.steps * 1e6
        finally:
            mujoco.set_mjcb_control(installed)
        self.best_us = min(self.best_us, us)
        return us


def _against(baseline: Baseline, action, steps: int) -> tuple[float, float]:
    """(us per step of `action()`, which runs `steps` physics steps; its ratio to the baseline):
    the best of REPEATS runs of each, interleaved."""
    best, bare = float("inf"), float("inf")
    for _ in range(REPEATS):
        bare = min(bare, baseline())
        start = time.perf_counter()
        action()
        best = min(best, (time.perf_counter() - start) / steps * 1e6)
    return best, best / bare


def _startup_s() -> float:
    """Wall time of `mjheli fly --headless --duration 0.02` in a fresh process (kernels cached)."""
    command = [sys.executable, "-m", "mjheli.cli", "fly", "--headless", "--duration", "0.02"]
    subprocess.run(command, check=True, capture_output=True, timeout=600)  # fills the cache if it is cold
    return _best_s(lambda _: subprocess.run(command, check=True, capture_output=True, timeout=600))


def run_logging(flight: float = 20.0, case: int = CASE) -> dict[str, float]:
    """Wall seconds of a closed-loop MuJoCo flight, its reference replay and its rerun logging."""
    controller = HoverController("derived")
    plant, reference = make_plant("mujoco"), make_plant("reference")
    start_state = initial_state(SCENARIOS[case].offsets)
    flown = []
    flight_wall = _best_s(lambda _: flown.append(fly(plant, controller, start_state, duration=flight, scenario=case)))
    trajectory = flown[-1]
    replayed = []
    replay_wall = _best_s(lambda _: replayed.append(replay(reference, trajectory)))
    replays = {"reference": replayed[-1]}
    with tempfile.TemporaryDirectory() as folder:
        paths = [Path(folder) / f"bench{i}.rrd" for i in range(REPEATS)]
        save_wall = _best_s(lambda i: save_recording(trajectory, replays, paths[i]))
    memory_wall = _best_s(lambda _: log_flight(new_stream(), trajectory, replays))
    return {
        "logging_case": case,
        "logging_samples": len(trajectory.time),
        "closed_loop_flight_wall_s": flight_wall,
        "closed_loop_real_time_factor": flight / flight_wall,
        "reference_replay_wall_s": replay_wall,
        "save_recording_wall_s": save_wall,
        "log_in_memory_wall_s": memory_wall,
        "logging_share_of_flight": save_wall / flight_wall,
    }


class Trimmed:
    """A controller of one's own that holds the hover trim: its own code costs next to nothing."""

    sample_time = 0.02
    name = "trimmed"

    def __init__(self, inputs: np.ndarray):
        self.inputs = inputs

    def reset(self) -> None:
        pass

    def update(self, t: float, observation: np.ndarray) -> np.ndarray:
        return self.inputs


def run_controller_loop(flight: float = 20.0) -> dict[str, float]:
    """The Python loop's own overhead for a controller of one's own on the reference model: the
    flight's wall time less the plant's physics (the same applied inputs stepped alone) and the
    controller's calls (timed alone), over the physics time. Best of REPEATS each."""
    hover = trim()
    controller, plant = Trimmed(hover.inputs), ReferenceModel()
    flown = []
    total = _best_s(lambda _: flown.append(fly_controller(plant, controller, hover.state, flight)))
    applied, observations = flown[-1].applied, flown[-1].state[:, :12]

    def physics(_):
        plant.reset(hover.state)
        for inputs in applied[:-1]:
            plant.step(inputs, n=20)

    def calls(_):
        for k, observation in enumerate(observations):
            controller.update(k * 0.02, observation)

    physics_s, calls_s = _best_s(physics), _best_s(calls)
    overhead = total - physics_s - calls_s
    return {"loop_flight_s": total, "loop_physics_s": physics_s, "loop_controller_s": calls_s,
            "loop_overhead_over_physics": overhead / physics_s}


def _stage(what: str) -> None:
    """One line on stderr per measurement: the whole run takes minutes."""
    print(f"bench: {what} ...", file=sys.stderr, flush=True)


def run_campaign_wall(flights: int) -> dict[str, float]:
    """Wall seconds of a default campaign of `flights` flights (kernels compiled first), and its
    extrapolation to CAMPAIGN_FLIGHTS."""
    with tempfile.TemporaryDirectory() as folder:
        run_campaign(Campaign(flights=2, duration=0.04), Path(folder) / "warm.parquet", progress=False)
        start = time.perf_counter()
        run_campaign(Campaign(flights=flights), Path(folder) / "bench.parquet", progress=False)
        wall = time.perf_counter() - start
    return {"campaign_flights": flights, "campaign_wall_s": wall, "campaign_extrapolated_s": wall * CAMPAIGN_FLIGHTS / flights}


def run(steps: int = 20000, flight: float = 20.0, batch: int = 1000, batch_seconds: float = 5.0,
        case: int = CASE, startup: bool = True, campaign: int = 1000) -> dict[str, float]:
    """The timings [us per physics step, per flight-step for batches], their ratios to the bare
    step, and the logging and start-up figures."""
    if steps < 3 or batch < 1 or not (math.isfinite(flight) and flight > 0.0 and batch_seconds > 0.0):
        raise ValueError(f"need steps >= 3, batch >= 1 and positive flights, got {steps}, {batch}, {flight}, {batch_seconds}")
    hover = trim()
    baseline = Baseline(steps)
    timings = {}
    for name, native in (("plant_python_callback", False), ("plant_native_callback", True)):
        _stage(f"MuJoCo plant steps, {'native' if native else 'Python'} callback")
        plant = MujocoPlant(native=native)
        plant.reset(hover.state)
        plant.step(hover.inputs, 10)
        count = steps if native else max(3, steps // 4)
        timings[name] = _against(baseline, lambda p=plant, c=count: p.step(hover.inputs, c), count)

    _stage("reference model, closed loop")
    controller = HoverController("derived")
    start = initial_state(SCENARIOS[case].offsets)
    fly(ReferenceModel(), controller, start, 0.04)  # compiled before timing
    timings["reference_closed_loop"] = _against(baseline, lambda: fly(ReferenceModel(), controller, start, flight),
                                                round(flight / 0.001))

    rng = np.random.default_rng(1)
    starts = np.tile(trim().state, (batch, 1))
    starts[:, 3:6] += rng.uniform(-3.0, 3.0, (batch, 3))
    starts[:, 6:9] += rng.uniform(-0.3, 0.3, (batch, 3))
    flight_steps = batch * round(batch_seconds / 0.001)
    for name, plant_name in (("batch", "reference"), ("mujoco_batch", "mujoco")):
        _stage(f"batch of {batch} flights on the {plant_name} plant")
        fly_batch(starts[:2], 0.04, plant=plant_name)  # compiled before timing
        timings[name] = _against(baseline, lambda p=plant_name: fly_batch(starts, batch_seconds, plant=p), flight_steps)

    _stage(f"vector env of {VECTOR_ENVS} episodes")
    vector = gymnasium.make_vec("mjheli/Hover-v0", num_envs=VECTOR_ENVS, vectorization_mode="vector_entry_point")
    vector.reset(seed=1)
    hold = np.tile(to_actions(hover.inputs, R50.input_limits), (VECTOR_ENVS, 1)).astype(np.float32)  # the trim, every episode
    vector.step(hold)  # compiled before timing
    env_steps = 50
    timings["vector_env"] = _against(baseline, lambda: [vector.step(hold) for _ in range(env_steps)], env_steps * VECTOR_ENVS)
    vector.close()

    result: dict[str, float] = {"bare_mj_step_us": baseline.best_us}
    for name, (us, ratio) in timings.items():
        result[f"{name}_us"] = us
        result[f"{name}_over_bare"] = ratio
    result["reference_closed_loop_real_time_factor"] = 1e3 / timings["reference_closed_loop"][0]
    result["batch_flights"] = batch
    result["batch_seconds"] = batch_seconds
    _stage("a controller of one's own on the reference model")
    result.update(run_controller_loop(flight))
    _stage("a MuJoCo flight, its replay and its recording")
    result.update(run_logging(flight, case))
    if startup:
        _stage("mjheli fly in a fresh process")
        result["startup_s"] = _startup_s()
    if campaign:
        _stage(f"a campaign of {campaign} flights")
        result.update(run_campaign_wall(campaign))
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="physics steps per plant timing, at least 3 (default 20000)")
    parser.add_argument("--flight", type=float, default=20.0, help="closed-loop flight length [s] (default 20)")
    parser.add_argument("--batch", type=int, default=1000, help="flights per batch (default 1000)")
    parser.add_argument("--batch-seconds", type=float, default=5.0, help="length of each batch flight [s] (default 5)")
    parser.add_argument("--no-startup", action="store_true", help="leave out the start-up time of a fresh `mjheli fly`")
    parser.add_argument("--campaign", type=int, default=1000,
                        help="flights of the timed campaign, extrapolated to 10,000 (default 1000; 0 leaves it out)")
    parser.add_argument("--case", type=int, choices=sorted(SCENARIOS), default=CASE,
                        help=f"Table 11.5 case of the closed-loop flights (default {CASE})")
    args = parser.parse_args(argv)
    if args.steps < 3 or args.batch < 1 or args.campaign < 0:
        parser.error("--steps must be at least 3, --batch at least 1 and --campaign not negative")
    if not (math.isfinite(args.flight) and args.flight > 0.0 and math.isfinite(args.batch_seconds) and args.batch_seconds > 0.0):
        parser.error("--flight and --batch-seconds must be positive and finite")
    r = run(args.steps, args.flight, args.batch, args.batch_seconds, args.case, startup=not args.no_startup,
          campaign=args.campaign)
    print(f"{'bare RK4 mj_step (baseline, best)':<48}{r['bare_mj_step_us']:8.2f} us")
    labels = {
        "plant_python_callback": "MuJoCo plant step, Python callback",
        "plant_native_callback": "MuJoCo plant step, native callback",
        "reference_closed_loop": f"reference closed-loop flight, per step ({args.flight:g} s)",
        "batch": f"batch of {args.batch} flights, per flight-step",
        "mujoco_batch": f"MuJoCo batch of {args.batch} flights, per flight-step",
        "vector_env": f"vector env of {VECTOR_ENVS} episodes, per env-step",
    }
    for name, label in labels.items():
        ratio, target = r[f"{name}_over_bare"], TARGETS[name]
        verdict = "met" if ratio <= target else "MISSED"
        print(f"{label:<48}{r[f'{name}_us']:8.3f} us  {ratio:6.3f} x bare  (target <= {target:g}: {verdict})")
    print(f"{'reference closed loop, real-time factor':<48}{r['reference_closed_loop_real_time_factor']:8.0f} x")
    overhead = r["loop_overhead_over_physics"]
    print(f"{'own controller, Python loop overhead / physics':<48}{overhead:8.2f}        "
          f"(target <= {LOOP_OVERHEAD_TARGET:g}: {'met' if overhead <= LOOP_OVERHEAD_TARGET else 'MISSED'})")
    print(f"{'MuJoCo closed-loop flight, case ' + str(r['logging_case']):<48}{r['closed_loop_flight_wall_s']:8.2f} s wall  "
          f"real-time factor {r['closed_loop_real_time_factor']:.0f}")
    print(f"{'reference replay of its inputs':<48}{r['reference_replay_wall_s']:8.3f} s wall")
    share = r["logging_share_of_flight"]
    print(f"{'rerun logging (save_recording)':<48}{r['save_recording_wall_s']:8.3f} s wall  {share:.0%} of the flight "
          f"(target <= {LOGGING_TARGET:.0%}: {'met' if share <= LOGGING_TARGET else 'MISSED'})")
    if "startup_s" in r:
        startup = r["startup_s"]
        print(f"{'mjheli fly, start to first flight (cached)':<48}{startup:8.2f} s  "
              f"(target <= {STARTUP_TARGET_S:g}: {'met' if startup <= STARTUP_TARGET_S else 'MISSED'})")
    if "campaign_wall_s" in r:
        extrapolated = r["campaign_extrapolated_s"]
        print(f"{'campaign of ' + str(r['campaign_flights']) + ' flights of 30 s':<48}{r['campaign_wall_s']:8.1f} s wall")
        print(f"{'  extrapolated to 10,000 flights':<48}{extrapolated:8.1f} s wall  "
              f"(target <= {CAMPAIGN_TARGET_S:g}: {'met' if extrapolated <= CAMPAIGN_TARGET_S else 'MISSED'})")


if __name__ == "__main__":
    main()
