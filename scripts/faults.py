"""Sensor faults flown, detected and accommodated: the README's table (issue 26).

    python scripts/faults.py [--seeds 1-5] [--false-alarm-seeds 1-900] [--jobs 2] [--json PATH] [--readme README.md]
    python scripts/faults.py --false-alarms-only --false-alarm-seeds 1-900 --json /tmp/false-alarms.json
    python scripts/faults.py --results /tmp/false-alarms.json --readme README.md

Every flight is a hold on models/r50-flight.toml with the derived design, the rtk sensors and the
typical servos, in a 5 m/s wind from the south with Dryden turbulence from the wind, for `DURATION` s;
each fault of `CASES` begins at `ONSET` + 0.5 (seed - 1) s, so that the seeds meet it at different
phases of the fixes and the gusts. A flight's figures: whether the monitor named a fault after the
onset (detected), whether it named the faulty sensor (isolated), the delay of its first event since
the onset (an alarm only once the fault has ended does not count), and the 95th percentile of the
horizontal distance of the TRUE position from the point while the fault acts ("during") and from
its end to the flight's ("after"); a flight that ends on the ground or diverges is a crash. Each
fault is flown with accommodation and, for the faults the issue judges (GPS dropouts and compass
faults) and a few others, without it too. The defaults are
the README's table: 5 seeds and 10 flight-hours of false-alarm replays (the README gives its time).

The false-alarm rate is measured by replaying the sensors, the filter and the monitor without the
plant (`mjheli.flights.fault_replay`) over the fault-free flight of seed 1, once per seed of
`--false-alarm-seeds`: the innovations are those of that flight's sensors with other noise, the
statistics the thresholds are derived from; a replay costs a fiftieth of a flight (26 simulated
seconds per CPU second). The fault-free flights' minutes before their onsets count too. The results go
to a JSON file and, with --readme, between `<!-- faults start -->` and `<!-- faults end -->`.
`--false-alarms-only` flies the fault-free flight and the replays alone (10 flight-hours: 900 seeds);
`--results JSON` writes the table of an earlier run without flying, and the results of a
`--false-alarms-only` run replace only the block's first paragraph, the false-alarm rate.
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import dataclasses
import json
import math
import signal
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from mjheli.cli import job_count, seed_range
from mjheli.conditions.flight_conditions import Conditions, Servos, Turbulence, Wind
from mjheli.conditions.sensor_faults import SensorFault
from mjheli.conditions.sensors import sensor_spec
from mjheli.control.fault_detection import FALSE_ALARM_RATE, faulty_sensor, first_detection
from mjheli.control.guidance import Waypoints, path_error
from mjheli.control.trim import trim
from mjheli.errors import MjheliError
from mjheli.flights.fault_replay import RecordedTruth, replay
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.physics.params import MODEL_DIR, load_params
from mjheli.plants.registry import make_plant

MODEL = MODEL_DIR / "r50-flight.toml"
WIND = 5.0  # m/s from the south
DURATION = 40.0  # s
ONSET, FAULT_LENGTH = 10.0, 15.0  # s: a fault with an end lasts FAULT_LENGTH
ORIGIN = (0.0, 0.0, 0.0)
START, END = "<!-- faults start -->", "<!-- faults end -->"


@dataclasses.dataclass(frozen=True)
class Case:
    channel: str
    kind: str
    size: float = 0.0
    ends: bool = True  # False: to the end of the flight
    judged: bool = False  # flown without accommodation too

    def fault(self, seed: int) -> SensorFault:
        start = ONSET + 0.5 * (seed - 1)
        return SensorFault(self.channel, self.kind, self.size, start, start + FAULT_LENGTH if self.ends else math.inf)

    @property
    def label(self) -> str:
        return f"{self.channel} {self.kind}" + (f" {self.size:g}" if self.size else "") + ("" if self.ends else " (to the end)")


CASES = (
    Case("gps", "dropout", judged=True),
    Case("gps", "stuck", judged=True),
    Case("gps", "noise", 10.0),
    Case("gps", "noise", 100.0),
    Case("gps_north", "bias", 0.05),
    Case("gps_north", "bias", 0.3, judged=True),
    Case("gps_north", "bias", 2.0),
    Case("gps_down", "bias", 0.3),
    Case("gps_east", "drift", 0.01),
    Case("gps_east", "drift", 0.05),
    Case("gps_velocity_north", "bias", 0.1),
    Case("gps_velocity_north", "bias", 0.3),
    Case("gps_east", "spike", 1.0),
    Case("compass", "bias", 0.05, judged=True),
    Case("compass", "bias", 0.3, judged=True),
    Case("compass", "bias", 2.0, judged=True),
    Case("compass", "drift", 0.005, judged=True),
    Case("compass", "drift", 0.02, judged=True),
    Case("compass", "stuck", judged=True),
    Case("compass", "dropout", judged=True),
    Case("compass", "noise", 10.0),
    Case("compass", "noise", 100.0),
    Case("compass", "spike", 0.5),
    Case("gyro_p", "bias", 0.05),
    Case("gyro_q", "stuck", judged=True),
    Case("gyro_r", "drift", 0.005),
    Case("gyro_p", "dropout", judged=True),
    Case("gyro_q", "noise", 1e4),
    Case("accel_z", "bias", 0.5),
    Case("accel_x", "dropout"),
)


@dataclasses.dataclass(frozen=True)
class Flight:
    case: str
    channel: str
    seed: int
    accommodate: bool
    onset: float
    end: float  # s, the fault's end (inf: to the end of the flight)
    crash: str  # "" or what ended the flight
    hold_during: float  # m, 95th percentile of the horizontal distance while the fault acts; nan for a crash
    hold_after: float  # m, the same from the fault's end on; nan for a crash or a fault to the end
    delay: float  # s, of the first event after the onset; nan: not detected
    isolated: bool  # the first event names the faulty sensor
    sensor: str  # what the first event named
    false_alarms: int  # events before the onset
    events: tuple[str, ...]


def _conditions(seed: int) -> Conditions:
    return Conditions(wind=Wind(WIND, 0.0, 0.0), turbulence=Turbulence(seed=seed), servos=Servos())


def fly_case(case: Case | None, seed: int, accommodate: bool):
    """One hold with the fault of `case` (None: none); the Flight, and the trajectory without a fault."""
    params = load_params(MODEL)
    sensors = sensor_spec("rtk")
    faults = () if case is None else (case.fault(seed),)
    onset = faults[0].start if faults else DURATION
    end = min(faults[0].end, DURATION) if faults else DURATION
    label = "none" if case is None else case.label
    channel = "" if case is None else case.channel
    crash, during, after = "", math.nan, math.nan
    try:
        flight = fly_mission(make_plant("mujoco", params), controller_for("derived", params, sensors), trim(params).state, DURATION,
                             conditions=_conditions(seed), sensors=sensors, sensor_seed=seed, waypoints=Waypoints.hold(ORIGIN),
                             faults=faults, accommodate=accommodate)
    except MjheliError as error:
        flight, crash, all_events = None, f"crash at t = {getattr(error, 'time', math.nan):.1f} s", getattr(error, "fault_events", ())
    else:
        all_events = flight.mission.events
        distance = path_error(flight.state[:, :3], np.zeros((1, 3)))
        during = _percentile(distance[(flight.time >= onset - 1e-9) & (flight.time < end - 1e-9)])
        after = _percentile(distance[flight.time >= end - 1e-9])
    events = [e for e in all_events if e.sensor != "position"]
    first = first_detection(events, onset)
    if first is not None and first.time >= end - 1e-9:
        first = None  # found only when the fault ended: not detected while it acted
    result = Flight(label, channel, seed, accommodate, onset, end, crash, during, after,
                    math.nan if first is None else first.time - onset, first is not None and first.sensor == faulty_sensor(channel),
                    "" if first is None else first.sensor, sum(e.time < onset - 1e-9 for e in events),
                    tuple(f"{e.time:.2f} s {e.text}" for e in all_events))
    return result, flight if case is None else None


def _percentile(error: np.ndarray) -> float:
    """The 95th percentile of a hold's errors, nan for none (a fault to the flight's end has no "after")."""
    return float(np.percentile(error, 95)) if len(error) > 1 else math.nan


def _fly(task):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the conditions are consistent: a warning here is a fault of the script
        return fly_case(*task)


def _replay(task) -> tuple[int, list, float]:
    """(seed, its false alarms as (time, sensor, test), seconds replayed) of one fault-free replay."""
    truth, seed = task
    monitor = replay(truth, sensor_spec("rtk"), seed)
    return seed, [(event.time, event.sensor, event.test) for event in monitor.events], float(truth.time[-1])


def run(seeds=range(1, 6), false_alarm_seeds=range(1, 901), jobs: int = 2) -> dict:
    """Every case and seed (with and, where judged, without accommodation), and the false-alarm replays;
    no seeds: the fault-free flight and the replays alone."""
    started = time.time()
    tasks = [(None, 1, True)] + [(case, seed, True) for case in CASES for seed in seeds]
    tasks += [(case, seed, False) for case in CASES if case.judged for seed in seeds]
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs, initializer=signal.signal,
                                                initargs=(signal.SIGINT, signal.SIG_IGN)) as pool:  # Ctrl-C: main's to answer
        try:
            flown = list(pool.map(_fly, tasks))
            reference = flown[0][1]
            truth = RecordedTruth(reference, load_params(MODEL).g)
            replays = list(pool.map(_replay, [(truth, seed) for seed in false_alarm_seeds]))
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    flights = [flight for flight, _ in flown[1:]]
    reference_flight = flown[0][0]
    pre_onset = sum(f.onset for f in flights)  # a crash comes after the onset
    alarms = sum(f.false_alarms for f in flights) + reference_flight.false_alarms
    replayed = sum(seconds for _, _, seconds in replays)
    replay_alarms = sum(len(events) for _, events, _ in replays)
    return {"flights": [dataclasses.asdict(f) for f in flights], "reference": dataclasses.asdict(reference_flight),
            "false_alarms": {"replayed_s": replayed, "replay_alarms": replay_alarms, "flown_s": pre_onset + DURATION,
                             "flown_alarms": alarms, "replay_seeds": [seed for seed, _, _ in replays],
                             "replay_events": [[seed, *event] for seed, events, _ in replays for event in events]},
            "wall_s": time.time() - started}


def _rate_bound(alarms: int, hours: float) -> float:
    """The one-sided 95 % upper bound of a Poisson rate with `alarms` counted in `hours` (Garwood's)."""
    return float(chi2.ppf(0.95, 2 * (alarms + 1)) / 2.0 / hours)


def false_alarm_line(counts: dict) -> str:
    """The block's first paragraph: the false alarms counted in the replays and the flights before their faults."""
    hours = (counts["replayed_s"] + counts["flown_s"]) / 3600.0
    alarms = counts["replay_alarms"] + counts["flown_alarms"]
    line = (f"False alarms: {alarms} in {hours:.2f} h of fault-free flight ({counts['replayed_s'] / 3600:.2f} h replayed on "
            f"{len(counts['replay_seeds'])} sensor seeds without the plant, {counts['flown_s'] / 3600:.2f} h flown before the "
            f"faults' onsets): {alarms / hours:.2f} per hour, at most {_rate_bound(alarms, hours):.2f} per hour (95 % upper "
            f"bound); the thresholds are set for {FALSE_ALARM_RATE:g} per hour and test.")
    events = counts["replay_events"]
    if events:
        tests = collections.Counter(f"{sensor} {test}" for _, _, sensor, test in events)
        seeds = collections.Counter(seed for seed, *_ in events)
        worst, most = seeds.most_common(1)[0]
        line += (f" In the replays, by test: {', '.join(f'{name} {count}' for name, count in tests.most_common())}; "
                 f"{len(seeds)} of the {len(counts['replay_seeds'])} replays alarmed, the most {most} times (seed {worst}).")
    return line


def table(results: dict) -> str:
    """The README block: the false-alarm rate, then per fault the detection and the hold with and without accommodation
    (the false-alarm rate alone for a run without fault flights)."""
    flights = [Flight(**{**f, "events": tuple(f["events"])}) for f in results["flights"]]
    if not flights:
        return false_alarm_line(results["false_alarms"])
    seeds = sorted({f.seed for f in flights})
    lines = [false_alarm_line(results["false_alarms"]), "",
             f"Each fault from t = {ONSET:g} s (+ 0.5 s per seed), {FAULT_LENGTH:g} s long unless marked, seeds {seeds[0]}-{seeds[-1]}, "
             f"{DURATION:g} s holds on r50-flight.toml, rtk, W = {WIND:g} m/s with turbulence, servos. Detected: an alarm while the fault "
             "acts (crashed flights too); isolated: the sensors the first alarms named, and how often; delay: of the first "
             "alarm, median and 95th percentile over the detected; hold: 95th percentile of the true horizontal distance "
             "from the point while the fault acts / after its end, the worst seed.",
             "", "| fault | detected | isolated as | delay median, p95 | hold, accommodated | hold, not accommodated |",
             "|---|---|---|---|---|---|"]
    for case in CASES:
        mine = [f for f in flights if f.case == case.label]
        on = [f for f in mine if f.accommodate]
        off = [f for f in mine if not f.accommodate]
        delays = [f.delay for f in on if not math.isnan(f.delay)]
        named = collections.Counter(f.sensor for f in on if f.sensor)
        isolated = ", ".join(f"{sensor} {count}" for sensor, count in sorted(named.items(), key=lambda item: (-item[1], item[0])))
        delay = f"{np.median(delays):.2f} s, {np.percentile(delays, 95):.2f} s" if delays else "-"
        lines.append(f"| {case.label} | {len(delays)}/{len(on)} | {isolated or '-'} | {delay} | {_hold(on)} | "
                     f"{_hold(off) if off else 'not flown'} |")
    return "\n".join(lines)


def _hold(flights: list[Flight]) -> str:
    """The worst seed's hold during / after the fault (m), or the crashes."""
    crashes = [f for f in flights if f.crash]
    if crashes:
        return f"{len(crashes)}/{len(flights)} crashed (seed {crashes[0].seed}: {crashes[0].crash})"
    after = [f.hold_after for f in flights if not math.isnan(f.hold_after)]
    return f"{max(f.hold_during for f in flights):.2f} / " + (f"{max(after):.2f} m" if after else "- m")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seed_range, default=range(1, 6), help="seeds of the fault flights, FIRST-LAST (default 1-5)")
    parser.add_argument("--false-alarm-seeds", type=seed_range, default=range(1, 901),
                        help="sensor seeds of the fault-free replays, FIRST-LAST (default 1-900: 10 flight-hours)")
    parser.add_argument("--jobs", type=job_count, default=2, help="processes (default 2)")
    parser.add_argument("--json", type=Path, default=Path("faults.json"), help="where to write the results (default faults.json)")
    parser.add_argument("--readme", type=Path, default=None, help="write the table into this README's faults block")
    parser.add_argument("--false-alarms-only", action="store_true", help="fly no faults: the fault-free flight and the replays alone")
    parser.add_argument("--results", type=Path, default=None, help="fly nothing: the table of this earlier run's JSON")
    args = parser.parse_args(argv)
    if args.readme is not None:
        try:
            text = args.readme.read_text()
        except (OSError, UnicodeDecodeError) as error:
            parser.error(f"cannot read the README {args.readme}: {error}")
        if START not in text or END not in text:
            parser.error(f"{args.readme} has no {START} ... {END} block")
    if args.results is None and not args.json.parent.is_dir():
        parser.error(f"cannot write the results to {args.json}: no folder {args.json.parent}")
    if args.results is not None:
        try:
            results = json.loads(args.results.read_text())
            block = table(results)
        except (OSError, ValueError) as error:
            parser.error(f"cannot read the results {args.results}: {error}")
        except (KeyError, TypeError, AttributeError) as error:  # another program's JSON, or an older faults.py's
            parser.error(f"{args.results} is not a result of this faults.py ({type(error).__name__}: {error}): fly it again")
    else:
        try:
            results = run(range(0) if args.false_alarms_only else args.seeds, args.false_alarm_seeds, args.jobs)
        except KeyboardInterrupt:
            print("faults.py: interrupted; nothing written", file=sys.stderr)
            raise SystemExit(130) from None
        args.json.write_text(json.dumps(results, indent=1))
        block = table(results)
    print(block)
    if args.readme is not None:
        text = args.readme.read_text()
        head, body, tail = text[: text.find(START) + len(START)], text[text.find(START) + len(START): text.find(END)], text[text.find(END):]
        if not results["flights"]:  # the false-alarm paragraph alone: the fault table below it stays
            rest = body.strip().partition("\n\n")[2]
            block = f"{block}\n\n{rest}" if rest else block
        args.readme.write_text(f"{head}\n{block}\n{tail}")


if __name__ == "__main__":
    main()
