"""The `mjheli` command: `mjheli fly` (the main job), `mjheli scenarios` (Table 11.5),
`mjheli campaign` (thousands of flights over an envelope) and `mjheli trim` (steady flight across airspeed)."""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import logging
import math
import os
import re
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from mjheli.campaigns.envelope import SAMPLERS, Envelope, load_envelope, parse_number
from mjheli.conditions.flight_conditions import (
    FEET_20,
    MAX_HEIGHT,
    MAX_SHEAR_EXPONENT,
    MAX_WIND_SPEED,
    Conditions,
    Servos,
    Turbulence,
    Wind,
)
from mjheli.conditions.sensor_faults import load_faults, parse_fault, parse_fault_range
from mjheli.conditions.sensors import PRESETS, SensorSpec, sensor_spec
from mjheli.conditions.turbulence import MAX_HEIGHT as MAX_TURBULENCE_HEIGHT
from mjheli.conditions.turbulence import SEVERITY_W20
from mjheli.control.controller import HoverController
from mjheli.control.controllers import CONTROLLERS, make_controller
from mjheli.control.design import DESIGNS
from mjheli.control.guidance import LIMIT_UNITS, MAP_SIZE, Guidance, GuidanceLimits, Waypoints, checked_heading, path_error, path_progress
from mjheli.control.interface import checked_controller
from mjheli.control.mission_file import load_mission
from mjheli.control.phases import SKID_DEPTH, FlightPlan, Landing, TakeOff, planned_duration, resting_state
from mjheli.control.trim import TrimSweep, sweep_speeds, trim, trim_sweep
from mjheli.errors import ConditionsWarning, InputError, MjheliError, ParameterError, RecordingError, TrimError, ViewerError
from mjheli.flights.flight import (
    MAX_DURATION,
    OFFSET_KINDS,
    checked_duration,
    checked_offset,
    fly,
    initial_state,
    largest_velocity_difference,
    replays_on_other_plants,
    saturation_share,
    time_to_hover,
)
from mjheli.flights.mission import check_above_ground, controller_for, fly_mission
from mjheli.flights.scenario_table import format_table, run_scenarios
from mjheli.flights.scenarios import SCENARIOS
from mjheli.flights.touchdown import summary_lines
from mjheli.physics.compiled import compile_notice
from mjheli.physics.params import R50, Params, load_params
from mjheli.physics.state import POSITION, STATE_NAMES
from mjheli.plants.registry import PLANTS, make_plant
from mjheli.recording import viewer
from mjheli.recording.files import check_directory, check_target

DEFAULT_CASE = 8  # phi = theta = psi = pi/4: a recovery that moves every axis
CONTROLLER_METAVAR = "NAME|MODULE:NAME|FILE.py:NAME"
CONTROLLER_HELP = (f"a controller in place of a design (mjheli.control.interface): a registered one ({', '.join(CONTROLLERS)}), "
                   "or a class or factory taking the Params from a module or a file, e.g. my_controllers.py:Mine")
DEFAULT_RECORDING = "mjheli-fly.rrd"
DEFAULT_CAMPAIGN = "mjheli-campaign.parquet"
DASK_TIMEOUT_S = 10.0  # how long --scheduler waits for the scheduler to answer
FLIGHT_PLANT = "mujoco"  # `mjheli fly` flies here and replays the inputs on the other plants
DEFAULT_DURATION = 20.0  # s that `mjheli fly` flies, unless it flies a path
SETTLING_TIME = 10.0  # s that `mjheli fly` adds to a path's own time, to come to rest at its end


class ProgressBar:
    """`run_scenarios` progress as a tqdm bar on stderr, quiet when stderr is not a terminal."""

    def __init__(self):
        self.bar = None

    def __call__(self, done: int, total: int, label: str) -> None:
        from tqdm import tqdm

        if self.bar is None:
            self.bar = tqdm(total=total, unit="flight", desc="scenarios", disable=None)
        self.bar.set_postfix_str(label, refresh=False)
        self.bar.update(done - self.bar.n)
        if done == total:
            self.bar.close()


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are one line, what is wrong and where the help is (exit status 2), not the usage too."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _shown(text: str) -> str:
    """An argument as an error message quotes it: whole, or its start and its length when it is long."""
    return repr(text) if len(text) <= 40 else f"{text[:20]!r}... ({len(text)} characters)"


def _number(text: str) -> float:
    """`parse_number` for argparse."""
    try:
        return parse_number(text)
    except InputError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _limit(text: str) -> tuple[str, float]:
    """NAME=VALUE for a guidance limit, e.g. yaw_rate=0.3 (checked with the path, in `_waypoints`)."""
    name, sep, value = text.partition("=")
    if not sep or name not in LIMIT_UNITS:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE with NAME one of {', '.join(LIMIT_UNITS)}, got {_shown(text)}")
    return name, _number(value)


def _offset(text: str) -> tuple[str, float]:
    """NAME=VALUE for an initial offset from hover, e.g. phi=pi/4, within the start's OFFSET_LIMITS."""
    name, sep, value = text.partition("=")
    if not sep or name not in STATE_NAMES:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE with NAME one of {', '.join(STATE_NAMES)}, got {_shown(text)}")
    try:
        return name, checked_offset(name, _number(value))
    except InputError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


class _NamedValues(argparse.Action):
    """Collects a repeated NAME=VALUE option (--offset, --limit); a name given twice is an error, not a silent overwrite."""

    def __call__(self, parser, namespace, value, option_string=None):
        offsets = list(getattr(namespace, self.dest) or [])
        if value[0] in dict(offsets):
            raise argparse.ArgumentError(self, f"{value[0]} is given more than once")
        setattr(namespace, self.dest, [*offsets, value])


def duration_argument(text: str) -> float:
    """A flight duration for argparse: a whole number of controller samples, at most MAX_DURATION."""
    try:
        return checked_duration(float(text))
    except ValueError as error:  # InputError is one
        raise argparse.ArgumentTypeError(f"{_shown(text)}: {error}") from None


def figure_argument(text: str) -> Path:
    """A figure's path for argparse, checked before anything flies (`check_target`)."""
    try:
        return check_target(text, "the figure")
    except MjheliError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _viewer_url(text: str) -> str:
    """A rerun viewer URL for argparse, checked before the flight rather than after it."""
    try:
        viewer.address(text)
    except InputError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def format_share(share: float) -> str:
    """A share of samples as a percentage with one decimal, so that a little clipping shows: "0%"
    only for none, "<0.1%" for a little, ">99.9%" for all but a little, "100%" for all."""
    if share in (0.0, 1.0):
        return f"{share:.0%}"
    if round(100 * share, 1) == 0.0:
        return "<0.1%"
    if round(100 * share, 1) == 100.0:
        return ">99.9%"
    return f"{share:.1%}"


def _print(text: str) -> None:
    """Print to stdout; once a reader has gone (`mjheli fly | head -1`), go on without output."""
    try:
        print(text, flush=True)
    except BrokenPipeError:
        # The buffered text would fail again at exit: point stdout at /dev/null instead.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _cases(text: str) -> list[int]:
    try:
        cases = [int(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"cases must be a comma-separated list such as 1,4,10, got {_shown(text)}") from None
    unknown = [case for case in cases if case not in SCENARIOS]
    if unknown:
        raise argparse.ArgumentTypeError(f"no such case(s) {_shown(', '.join(map(str, unknown)))}: Table 11.5 has cases 1-10")
    repeated = sorted({case for case in cases if cases.count(case) > 1})
    if repeated:
        raise argparse.ArgumentTypeError(f"case(s) {', '.join(map(str, repeated))} given more than once in {text!r}")
    return cases


MAX_WHOLE = 2**64 - 1  # the largest whole number an option takes: a seed's 64 bits


def _whole(lowest: int, highest: int = MAX_WHOLE):
    def whole(text: str) -> int:
        try:
            value = int(text)
        except ValueError:  # not a whole number, or more than 4300 digits
            raise argparse.ArgumentTypeError(f"expected a whole number, got {_shown(text)}") from None
        if value < lowest:
            raise argparse.ArgumentTypeError(f"must be at least {lowest}, got {_shown(text)}")
        if value > highest:
            raise argparse.ArgumentTypeError(f"must be at most {highest}, got {_shown(text)}")
        return value
    return whole


def seed_range(text: str) -> range:
    """FIRST-LAST (or one seed) for argparse, as the scripts take seeds: whole numbers from 0, FIRST <= LAST."""
    first, _, last = text.partition("-")
    try:
        seeds = range(int(first), int(last or first) + 1)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected FIRST-LAST, whole numbers such as 1-5, got {text!r}") from None
    if seeds.start < 0 or not seeds:
        raise argparse.ArgumentTypeError(f"expected FIRST-LAST with 0 <= FIRST <= LAST, got {text!r}")
    return seeds


def job_count(text: str) -> int:
    """A number of processes for argparse, as the scripts take it: a whole number from 1 to 64."""
    try:
        jobs = int(text)
    except ValueError:
        jobs = 0
    if not 1 <= jobs <= 64:
        raise argparse.ArgumentTypeError(f"expected a whole number of processes from 1 to 64, got {text!r}")
    return jobs


def _mission_path(text: str) -> Path:
    """A mission file's path for argparse: not empty (Path("") would name the current directory)."""
    if not text:
        raise argparse.ArgumentTypeError("the path is empty: give a mission file such as models/missions/square.toml")
    return Path(text)


def _positive(text: str) -> float:
    value = _number(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def _share(text: str) -> float:
    value = _number(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"a share is between 0 and 1, got {text!r}")
    return value


def _range(text: str) -> tuple[str, tuple[float, float]]:
    """NAME=LOW:HIGH, e.g. psi=-pi:pi."""
    name, sep, bounds = text.partition("=")
    low, colon, high = bounds.partition(":")
    if not (sep and colon and name):
        raise argparse.ArgumentTypeError(f"expected NAME=LOW:HIGH, e.g. psi=-pi:pi, got {text!r}")
    return name, (_number(low), _number(high))


def _vector(text: str) -> tuple[float, float, float]:
    """N,E,D: three numbers (arithmetic on pi allowed)."""
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers N,E,D, e.g. 5,0,0, got {text!r}")
    return tuple(_number(part) for part in parts)


def _points(text: str) -> np.ndarray:
    """N,E,D;N,E,D;...: one or more points."""
    points = [_vector(point) for point in text.split(";") if point.strip()]
    if not points:
        raise argparse.ArgumentTypeError(f"expected one or more points N,E,D;N,E,D;..., e.g. 10,0,0;10,10,0, got {text!r}")
    return np.array(points)


def _sensors(text: str) -> SensorSpec:
    try:
        return sensor_spec(text)
    except MjheliError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _fault(text: str):
    try:
        return parse_fault(text)
    except MjheliError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _fault_range(text: str):
    try:
        return parse_fault_range(text)
    except MjheliError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _fault_file(text: str):
    try:
        return load_faults(text)
    except MjheliError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _servos(text: str) -> Servos:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected TAU,TRAVEL in seconds, e.g. 0.04,0.2, got {text!r}")
    try:
        return Servos(time_constant=_number(parts[0]), full_travel_time=_number(parts[1]))
    except MjheliError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _params_file(text: str) -> Params:
    """A parameter file for argparse, read, checked and trimmed before anything flies."""
    try:
        params = load_params(text)
        trim(params)  # a helicopter that cannot hover is a bad argument, not a failed flight
    except (ParameterError, TrimError) as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return params


def _designs(text: str) -> tuple[str, ...]:
    names = tuple(DESIGNS) if text == "all" else tuple(text.split(","))
    unknown = [name for name in names if name not in DESIGNS]
    if unknown or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected 'all' or distinct designs of {', '.join(DESIGNS)}, got {text!r}")
    return names


def _speeds(text: str) -> np.ndarray:
    """A sweep's speeds for argparse: A:B:STEP [m/s] (`sweep_speeds`), e.g. 0:20:1."""
    parts = text.split(":")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected A:B:STEP in m/s, e.g. 0:20:1, got {_shown(text)}")
    try:
        return sweep_speeds(*(_number(part) for part in parts))
    except InputError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mjheli", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)  # sub-parsers of the same class

    fly = commands.add_parser(
        "fly",
        help="fly a report scenario on the MuJoCo plant, the reference model alongside, and record it",
        description="Fly one scenario on the MuJoCo plant with the hover controller, replay its inputs on the "
        "reference model, print a summary, save a rerun recording and, if asked, show it in a viewer. "
        "Exit status 0 when the flight was flown and saved (a viewer that cannot be reached is reported "
        "but does not fail it), 1 when the flight failed or the recording cannot be written, 2 for bad "
        "arguments.",
    )
    fly.set_defaults(run=_fly, parser=fly)
    start = fly.add_mutually_exclusive_group()
    start.add_argument("--case", type=_whole(1, len(SCENARIOS)), default=None, metavar="N",
                       help=f"Table 11.5 case 1-10 (default {DEFAULT_CASE})")
    start.add_argument("--offset", type=_offset, action=_NamedValues, metavar="NAME=VALUE",
                       help="custom initial offset from hover, repeatable, e.g. --offset phi=pi/4 --offset u=3; at most "
                       + ", ".join(f"{limit:g} {unit} for {'/'.join(names)}" for names, (limit, unit) in OFFSET_KINDS.items()))
    flown = fly.add_mutually_exclusive_group()
    flown.add_argument("--design", choices=tuple(DESIGNS), default=None, help="controller design (default derived)")
    flown.add_argument("--controller", default=None, metavar=CONTROLLER_METAVAR, help=CONTROLLER_HELP)
    fly.add_argument("--duration", type=duration_argument, default=None,
                     help=f"seconds to fly, at most {MAX_DURATION:g} (default {DEFAULT_DURATION:g}; with --square or --waypoints "
                     f"the time the path's reference takes, stopping at each corner, plus {SETTLING_TIME:g} s to settle)")
    fly.add_argument("--params", type=_params_file, default=R50, metavar="FILE.toml",
                     help="the helicopter, a file shaped like models/r50.toml (default: the report's R-50)")
    real = fly.add_argument_group(
        "real conditions", "wind, turbulence, sensors, servos and a position loop (mjheli.flights.mission); none of them: the "
        "report's still air, perfect sensors and instant actuators")
    real.add_argument("--wind", type=_vector, default=None, metavar="N,E,D",
                      help=f"steady wind [m/s, NED, the way the air moves] at --wind-height, e.g. --wind 5,0,0; at most "
                      f"{MAX_WIND_SPEED:g} m/s")
    real.add_argument("--wind-height", type=_number, default=FEET_20, metavar="M",
                      help=f"height of the --wind figure above the ground, above 0 and at most {MAX_HEIGHT:g} m "
                      f"(default {FEET_20:g} m, 20 ft)")
    real.add_argument("--wind-shear", type=_number, default=0.0, metavar="ALPHA",
                      help=f"power-law exponent of the wind with height, 0 to {MAX_SHEAR_EXPONENT:g} (default 0: uniform; "
                      "1/7 open country)")
    real.add_argument("--turbulence", nargs="?", choices=(*SEVERITY_W20, "wind"), const="wind", default=None,
                      help="Dryden turbulence (MIL-F-8785C) at the height and airspeed flown: bare or 'wind', its intensity from "
                      "the wind at 20 ft (sigma_w = 0.1 W20); a severity sets W20 to 15, 30 or 45 kt, with a warning where "
                      "that contradicts --wind")
    real.add_argument("--turbulence-seed", type=_whole(0), default=0, metavar="N", help="seed of the gusts (default 0)")
    real.add_argument("--height", type=_number, default=10.0, metavar="M",
                      help=f"height above flat ground at the start, above 0 and at most {MAX_HEIGHT:g} m (with turbulence "
                      f"{MAX_TURBULENCE_HEIGHT:g} m; default 10 m), for the wind profile and turbulence")
    real.add_argument("--sensors", type=_sensors, default=None, metavar="NAME|FILE",
                      help=f"sensors: a preset ({', '.join(PRESETS)}) or a file with a [sensors] section (default ideal)")
    real.add_argument("--sensor-seed", type=_whole(0), default=0, metavar="N", help="seed of the sensor noise (default 0)")
    real.add_argument("--servos", nargs="?", type=_servos, const=Servos(), default=None, metavar="TAU,TRAVEL",
                      help="fly through servos: first-order lag TAU [s] and full travel time [s] "
                      f"(bare --servos: {Servos().time_constant:g},{Servos().full_travel_time:g})")
    path = real.add_mutually_exclusive_group()
    path.add_argument("--hold", type=_vector, nargs="?", const=(0.0, 0.0, 0.0), default=None, metavar="N,E,D",
                      help="hold a position [m NED] with the GPS (bare --hold: where the flight starts)")
    path.add_argument("--waypoints", type=_points, default=None, metavar="N,E,D;N,E,D;...",
                      help="fly through these points [m NED], then hold the last")
    path.add_argument("--square", type=_number, default=None, metavar="SIDE",
                      help="fly a square of SIDE m (north, east, south, west) from the start and hold there; every point "
                      f"of a path lies within {MAP_SIZE:g} m of the start")
    real.add_argument("--speed", type=_positive, default=None, metavar="V",
                      help=f"speed limit along the path of --hold, --waypoints or --square (default {Waypoints.speed:g} m/s)")
    real.add_argument("--heading", type=_number, default=None, metavar="RAD",
                      help="heading to turn to, the shorter way at the yaw-rate limit, and hold, with --hold, --waypoints or "
                      "--square, within +-2 pi (default: the heading at the start)")
    real.add_argument("--turn-at", type=_number, default=None, metavar="S",
                      help="time [s] at which the turn to --heading begins, before the flight ends (default 0)")
    real.add_argument("--face-course", action="store_true",
                      help="with --waypoints or --square, turn at rest before each leg to face along it, so the flight is "
                      "forward (what the scheduled design's trims fly); not with --heading")
    ground = fly.add_argument_group(
        "take-off and landing", "from rest on the skids on the ground --height below z = 0, and back onto it "
        "(mjheli.control.phases; the MuJoCo plant)")
    ground.add_argument("--takeoff", type=_positive, default=None, metavar="HEIGHT",
                        help="start resting on the ground, lift off and climb to HEIGHT m (the skids over the ground) "
                        "before --hold, --waypoints or --square (a square then starts at the top of the climb)")
    ground.add_argument("--land", action="store_true",
                        help="after the path (or the climb), land below where the flight started")
    ground.add_argument("--mission", type=_mission_path, default=None, metavar="FILE.toml",
                        help="fly a mission file (models/missions/*.toml: take-off, path, hold, land) instead of --takeoff, "
                        "--land, --hold, --waypoints and --square")
    limits = GuidanceLimits()
    faults = fly.add_argument_group("sensor faults (mjheli.conditions.sensor_faults; they need --sensors)")
    faults.add_argument("--fault", type=_fault, action="append", default=[], metavar="CHANNEL=KIND[:SIZE]@START[:END]",
                        help="a sensor fault, repeatable: e.g. gyro_p=stuck@12, gps=dropout@20:35, compass=bias:0.3@15")
    faults.add_argument("--faults", type=_fault_file, default=(), metavar="FILE.toml", help="the [[fault]] tables of a file")
    faults.add_argument("--no-accommodation", action="store_true",
                        help="detect and log faults, but exclude no sensor and keep holding position")
    real.add_argument("--limit", type=_limit, action=_NamedValues, metavar="NAME=VALUE",
                      help="a limit of the reference motion along the path, repeatable: "
                      + ", ".join(f"{name} (default {getattr(limits, name):g} {unit})" for name, unit in LIMIT_UNITS.items()))
    recording = fly.add_argument_group("recording")
    recording.add_argument("--save", default=None, metavar="PATH",
                           help=f"where to write the .rrd recording (default ./{DEFAULT_RECORDING}); a path that "
                           "cannot be written is refused before the flight (exit status 1), and an older file "
                           "there is replaced only by a complete recording")
    shown = recording.add_mutually_exclusive_group()
    shown.add_argument("--spawn", action="store_true", help="then open the saved recording in a new rerun viewer")
    shown.add_argument("--connect", nargs="?", type=_viewer_url, const=viewer.DEFAULT_URL, default=None,
                       metavar="URL", help=f"then stream it to a running rerun viewer (default {viewer.DEFAULT_URL}), "
                       f"giving up after {viewer.SEND_TIMEOUT:g} s")
    recording.add_argument("--headless", action="store_true", help="no recording and no viewer: print the summary only")

    scenarios = commands.add_parser(
        "scenarios",
        help="fly the ten cases of Table 11.5 and print a table",
        description="Fly the cases of Table 11.5 on the chosen plants with the chosen controller designs and "
        "print, per flight, the time to hover against the report's, the share of samples in which each input "
        "saturated and the largest difference in body velocity between the plants.",
    )
    scenarios.set_defaults(run=_scenarios, parser=scenarios)
    scenarios.add_argument("--plant", choices=(*PLANTS, "both"), default="both",
                           help="plant to fly on: the MuJoCo plant, the Newton-Euler reference model or both "
                           "(default both)")
    scenarios.add_argument("--design", choices=(*DESIGNS, "all"), default=None,
                           help="controller design: the report's matrices (paper), flown with Simulink's integrators "
                           "(paper-simulink) or with integral action on the heading only (paper-heading), ours (derived), "
                           "ours with bounded errors (governed) or all (default derived, or none with --controller)")
    scenarios.add_argument("--controller", default=None, metavar=CONTROLLER_METAVAR,
                           help=CONTROLLER_HELP + "; flown beside --design where both are given")
    scenarios.add_argument("--duration", type=duration_argument, default=30.0,
                           help=f"seconds per case, at most {MAX_DURATION:g} (default 30)")
    scenarios.add_argument("--params", type=_params_file, default=R50, metavar="FILE.toml",
                           help="the helicopter, a file shaped like models/r50.toml (default: the report's R-50)")
    scenarios.add_argument("--cases", type=_cases, default=None, metavar="LIST", help="distinct cases, e.g. 1,4,10 (default all)")
    scenarios.add_argument("--json", action="store_true",
                           help="print one JSON array of objects instead of the table, one object per case, "
                           "plant and design")

    campaign = commands.add_parser(
        "campaign",
        help="fly thousands of closed-loop flights from starts drawn over an envelope; write a Parquet file",
        description="Draw FLIGHTS starts (and parameter spreads) from an envelope, fly each closed loop on the "
        "compiled reference model with every chosen design, fly a share of them again on the MuJoCo plant, and "
        "write one row per flight and design to a Parquet file; then print the recovery per design. Finished "
        "chunks are kept in OUT.partial/, so an interrupted campaign resumes when the same command runs again. "
        "Exit status 0 when the file is complete, 1 when it cannot be written or resumed, 2 for bad arguments, "
        "130 when interrupted.",
    )
    campaign.set_defaults(run=_campaign, parser=campaign)
    campaign.add_argument("--flights", type=_whole(1), default=1000,
                          help="number of starts (default 1000; at most 10,000,000, and flights x designs x duration at most "
                          "1e9 s of flight)")
    campaign.add_argument("--seed", type=_whole(0), default=1, help="seed of the sample (default 1)")
    campaign.add_argument("--sampler", choices=SAMPLERS, default="sobol",
                          help="scrambled Sobol sequence, Latin hypercube or plain random (default sobol)")
    campaign.add_argument("--envelope", type=Path, default=None, metavar="FILE.toml",
                          help="envelope file with [start], [parameters] and [conditions] ranges (default: the README's "
                          "envelope)")
    campaign.add_argument("--range", type=_range, action="append", default=[], metavar="STATE=LOW:HIGH", dest="ranges",
                          help="start offset range of one state, repeatable, e.g. --range psi=-pi:pi; LOW = HIGH fixes it")
    campaign.add_argument("--spread", type=_range, action="append", default=[], metavar="FIELD=LOW:HIGH", dest="spreads",
                          help="relative spread of a parameter-file field, repeatable, e.g. --spread m=-0.1:0.1")
    campaign.add_argument("--condition", type=_range, action="append", default=[], metavar="NAME=LOW:HIGH", dest="conditions",
                          help="range of a flight condition, repeatable: wind_speed [m/s at 20 ft, 0 to 60], wind_direction "
                          "[rad, the way it blows, -2 pi to 2 pi], e.g. --condition wind_speed=0:8 --condition wind_direction=-pi:pi")
    campaign.add_argument("--turbulence", nargs="?", choices=(*SEVERITY_W20, "wind"), const="wind", default=None,
                          help="every flight in Dryden turbulence, each with its own seed: bare or 'wind', its intensity from the "
                          "flight's own wind at 20 ft; a severity sets W20 to 15, 30 or 45 kt, with a warning where that "
                          "contradicts the winds")
    campaign.add_argument("--sensors", default=None, metavar="NAME|FILE",
                          help="every flight measured through these sensors (a preset or a file), each with its own seed")
    campaign.add_argument("--servos", action="store_true", help="every flight through the typical servos")
    campaign.add_argument("--fault", type=_fault_range, default=None, metavar="CHANNELS=KIND[:LOW..HIGH]@LOW..HIGH[+LENGTH]",
                          help="one sensor fault per flight (needs --sensors): a channel of the comma-separated list, the size and "
                          "the onset [s] uniform in their ranges, lasting LENGTH s (default: to the end), e.g. "
                          "compass=bias:0.05..0.5@10..20 or gps=dropout@10..20+15; the rows then say whether and how fast it was found")
    campaign.add_argument("--design", type=_designs, default=None, metavar="LIST",
                          help=f"comma-separated designs flown on the same starts, or 'all' ({', '.join(DESIGNS)}; "
                          "default governed, the design that recovers from the default envelope)")
    campaign.add_argument("--controller", action="append", default=None, metavar=CONTROLLER_METAVAR,
                          help=CONTROLLER_HELP + "; repeatable, flown after the designs on the same starts, one by one in "
                          "Python (on Dask: importable by the workers, MODULE:NAME on their path)")
    campaign.add_argument("--duration", type=duration_argument, default=None,
                          help="seconds per flight (default 30; with --mission the mission's planned duration, and never less)")
    campaign.add_argument("--mission", type=_mission_path, default=None, metavar="FILE.toml",
                          help="every flight flies this mission file (e.g. models/missions/square.toml) on the MuJoCo plant, from "
                          "rest on the skids, and is judged by its landing: landed, rough landing, never, ground, tipped over or "
                          "a failure; no start offsets (--range, an envelope's [start]) and no cross-check")
    campaign.add_argument("--height", type=_number, default=None, metavar="M",
                          help="height above flat ground at the start: a flight that comes down to it is 'ground' (default: no "
                          "ground in still air, as in the report; 10 m in real conditions, as mjheli fly)")
    campaign.add_argument("--params", type=_params_file, default=R50, metavar="FILE.toml",
                          help="the nominal helicopter, designed for and spread (default: the report's R-50, models/r50.toml)")
    campaign.add_argument("--cross-check", type=_share, default=None, metavar="SHARE",
                          help="share of the flights flown again on the MuJoCo plant (default 0.01; none with --mission)")
    campaign.add_argument("--chunk-size", type=_whole(1), default=250, help="flights per task and per partial file (default 250)")
    campaign.add_argument("--out", default=DEFAULT_CAMPAIGN,
                          help=f"results file (default ./{DEFAULT_CAMPAIGN}); OUT.sha256 beside it holds its checksum, and "
                          "OUT.lock keeps a second campaign from writing it at the same time")
    campaign.add_argument("--scheduler", type=_scheduler_address, default=None, metavar="ADDRESS",
                          help="fly the chunks on a Dask cluster, e.g. tcp://HOST:8786 (needs the dask extra); the campaign "
                          "gives up after 60 s without a worker")
    campaign.add_argument("--worst", type=_whole(0), default=5, help="worst flights listed per design (default 5)")
    campaign.add_argument("--figures", type=Path, default=None, metavar="DIR",
                          help="write region-of-attraction maps and time-to-hover histograms there (needs matplotlib)")
    campaign.add_argument("--record-worst", type=Path, default=None, metavar="DIR",
                          help="fly the listed worst flights again on both plants and save a rerun recording of each there")
    trim_command = commands.add_parser(
        "trim",
        help="trim the helicopter in steady flight across airspeed and print the trims as a table",
        description="Trim the reference model in steady flight at each airspeed of --speeds, at the same climb, turn "
        "rate, sideslip and wind (mjheli.control.trim, docs/model.md section 19), and print a table of the inputs, "
        "attitude, main-rotor power, thrust, induced velocity and residual; with --figures, draw the trim curves. The "
        "sweep stops at the first speed that cannot trim and says why. Exit status 0 when every speed trimmed, 1 when "
        "the sweep stopped early or the figure cannot be written, 2 for bad arguments.",
    )
    trim_command.set_defaults(run=_trim, parser=trim_command)
    trim_command.add_argument("--speeds", type=_speeds, default=sweep_speeds(0.0, 20.0, 1.0), metavar="A:B:STEP",
                              help="horizontal airspeeds [m/s] from A to B in steps of STEP (default 0:20:1)")
    trim_command.add_argument("--climb", type=_number, default=0.0, metavar="W", help="rate of climb [m/s, up positive] (default 0)")
    trim_command.add_argument("--turn-rate", type=_number, default=0.0, metavar="RAD/S",
                              help="heading rate [rad/s, positive turns right] of a steady turn (default 0: straight)")
    trim_command.add_argument("--sideslip", type=_number, default=0.0, metavar="RAD",
                              help="sideslip [rad, positive with the air from the right] (default 0: coordinated)")
    trim_command.add_argument("--wind", type=_vector, default=None, metavar="N,E,D",
                              help="steady wind [m/s, NED, the way the air moves]; the speeds are airspeeds (default still air)")
    trim_command.add_argument("--params", type=_params_file, default=R50, metavar="FILE.toml",
                              help="the helicopter, a file shaped like models/r50.toml (default: the report's R-50)")
    trim_command.add_argument("--figures", type=Path, default=None, metavar="DIR",
                              help="write the trim curves against airspeed there, trim_curves.png (needs matplotlib)")
    trim_command.add_argument("--json", action="store_true",
                              help="print one JSON object instead of the table: the trims, and why the sweep stopped (or null)")
    return parser


TRIM_COLUMNS = ("V", "u_col", "u_long", "u_lat", "u_ped", "theta", "phi", "power", "T", "v_i", "residual")


def trim_table(sweep: TrimSweep, params: Params) -> str:
    """`mjheli trim`'s table: one line per trimmed speed, then a line where the sweep stopped."""
    pedal = "rad" if params.blade_element_tail_rotor else "N"
    units = ("m/s", "rad", "rad", "rad", pedal, "rad", "rad", "W", "N", "m/s", "")
    lines = ["  ".join(f"{name:>9}" for name in TRIM_COLUMNS), "  ".join(f"{unit:>9}" for unit in units)]
    for t in sweep.trims:
        values = (t.speed, t.inputs[2], t.inputs[1], t.inputs[0], t.inputs[3], t.state[7], t.state[6])
        lines.append("  ".join([*(f"{v:9.4g}" if k == 0 else f"{v:9.5f}" for k, v in enumerate(values)),
                                f"{t.power:9.1f}", f"{t.thrust:9.2f}", f"{t.induced_velocity:9.4f}", f"{t.residual:9.1e}"]))
    if sweep.failure is not None:
        lines.append(f"stopped: {sweep.failure}")
    return "\n".join(lines)


def _trim_json(sweep: TrimSweep) -> str:
    rows = [{"speed": t.speed, "climb": t.climb, "turn_rate": t.turn_rate, "sideslip": t.sideslip,
             **dict(zip(("u_lat", "u_long", "u_col", "u_ped"), t.inputs.tolist())), "phi": float(t.state[6]),
             "theta": float(t.state[7]), "power": t.power, "thrust": t.thrust, "induced_velocity": t.induced_velocity,
             "residual": t.residual} for t in sweep.trims]
    return json.dumps({"trims": rows, "stopped": None if sweep.failure is None else str(sweep.failure)}, indent=2)


def _trim(args: argparse.Namespace) -> int:
    if args.figures is not None:
        if importlib.util.find_spec("matplotlib") is None:
            args.parser.error('--figures needs matplotlib: pip install "mjheli[figures]"')
        try:
            check_directory(args.figures, "the figures")
        except RecordingError as error:
            args.parser.error(f"argument --figures: {error}")
    try:
        sweep = trim_sweep(args.params, args.speeds, climb=args.climb, turn_rate=args.turn_rate, sideslip=args.sideslip,
                           wind=args.wind)
    except InputError as error:  # the flight's figures, checked by the first trim
        args.parser.error(str(error))
    _print(_trim_json(sweep) if args.json else trim_table(sweep, args.params))
    if args.figures is not None and sweep.trims:
        from mjheli.control.trim_figures import trim_curves

        try:
            path = trim_curves({args.params.label: sweep.trims}, args.figures / "trim_curves.png",
                               pedal_in_degrees={args.params.label: args.params.blade_element_tail_rotor},
                               title=f"trim of {args.params.label}: climb {args.climb:g} m/s, turn rate {args.turn_rate:g} rad/s")
        except OSError as error:
            print(f"mjheli trim: cannot write the figure in {args.figures}: {error}", file=sys.stderr)
            return 1
        if not args.json:
            _print(f"figure: {path}")
    return 0 if sweep.failure is None else 1


def _fly(args: argparse.Namespace) -> int:
    if args.headless and (args.spawn or args.connect is not None or args.save is not None):
        args.parser.error("--headless records nothing; it cannot be combined with --save, --spawn or --connect")
    try:  # the arguments that only mean something together, checked before anything flies or is written
        plan = _plan(args)
        waypoints = _waypoints(args) if plan is None else plan.waypoints
        conditions = _conditions(args)
        duration = _fly_duration(args, waypoints) if plan is None else _plan_duration(args, plan)
        if waypoints is not None and waypoints.turn_time >= duration:
            raise InputError(f"argument --turn-at: the turn at t = {waypoints.turn_time:g} s begins after the flight's "
                             f"{duration:g} s: turn earlier, or fly longer (--duration)")
        faults = (*args.fault, *args.faults)
        if (faults or args.no_accommodation) and (args.sensors is None or args.sensors.ideal):
            raise InputError(f"argument {'--no-accommodation' if not faults else '--fault'}: faults act on the readings the "
                             "navigation filter takes, and ideal sensors run none: give --sensors (e.g. rtk)")
    except MjheliError as error:
        args.parser.error(str(error))
    own = None if args.controller is None else _controller(args)
    design = args.design or "derived"
    target = None
    if not args.headless:
        try:
            target = check_target(DEFAULT_RECORDING if args.save is None else args.save)
        except RecordingError as error:
            print(f"mjheli fly: {error}; nothing was flown", file=sys.stderr)
            return 2
    if args.offset:
        offsets, scenario, label = dict(args.offset), None, ", ".join(f"{k} = {v:g}" for k, v in args.offset)
    elif (waypoints is not None or plan is not None) and args.case is None:  # a position task starts from hover
        offsets, scenario, label = {}, None, "hover start"
    else:
        scenario = SCENARIOS[args.case or DEFAULT_CASE]
        offsets, label = scenario.offsets, f"case {scenario.case}: {scenario.description}"
    params = args.params
    start = initial_state(offsets, params)
    if plan is not None and plan.takeoff is not None:
        start, label = resting_state(args.height), f"resting on the ground {args.height:g} m below z = 0"
    if conditions is not None or args.sensors is not None or waypoints is not None or plan is not None:
        try:  # a flight in real conditions has a ground
            check_above_ground(start, args.height)
        except InputError as error:
            args.parser.error(f"argument --height or --offset: {error}")
    case = scenario.case if scenario is not None else None
    try:
        plant = make_plant(FLIGHT_PLANT, params)
        if conditions is None and args.sensors is None and waypoints is None and plan is None:
            trajectory = fly(plant, own or HoverController(design, params), start, duration=duration, scenario=case)
        else:
            sensors = args.sensors or SensorSpec()
            with warnings.catch_warnings():  # turbulence that contradicts the wind: one line before the flight
                warnings.simplefilter("always", ConditionsWarning)
                warnings.showwarning = _one_line(warnings.showwarning, ConditionsWarning, "fly")
                trajectory = fly_mission(plant, own or controller_for(design, params, sensors), start, duration,
                                         conditions=conditions or Conditions(height=args.height), sensors=sensors,
                                         sensor_seed=args.sensor_seed, waypoints=None if plan is not None else waypoints,
                                         plan=plan, scenario=case, faults=faults, accommodate=not args.no_accommodation)
    except InputError as error:  # fly_mission's own checks of its arguments, before anything flies
        args.parser.error(str(error))
    except MjheliError as error:
        print(f"mjheli fly: the {FLIGHT_PLANT} flight failed: {error}", file=sys.stderr)
        if target is not None:
            print(f"mjheli fly: no recording was written{_older(target)}", file=sys.stderr)
        return 1
    replays, replay_notes = replays_on_other_plants(trajectory, params)

    flown_by = f"{design} design" if own is None else f"controller {trajectory.design}"
    lines = [f"mjheli fly: {label}, {flown_by}, {trajectory.time[-1]:g} s on the MuJoCo plant",
             f"  helicopter: {params.label}"]
    if waypoints is not None and len(waypoints.points) > 1:  # a path: how much of it was flown, not when it hovered
        length = float(waypoints.leg_lengths.sum())
        share = path_progress(trajectory.state[:, POSITION], waypoints) / length
        lines.append(f"  path completed: {format_share(share)} of {length:g} m at up to {waypoints.speed:g} m/s")
    elif plan is None:  # a take-off or a landing has its own figures (summary_lines)
        hover = time_to_hover(trajectory)
        lines.append(f"  time to hover: {'never' if hover is None else f'{hover:.2f} s'}"
                     + (f" (report: {scenario.report_time_s:g} s)" if scenario else ""))
    for name, states in replays.items():
        if len(states) > 1:
            difference = f"{largest_velocity_difference(trajectory.state[: len(states)], states):.3g} m/s"
        else:  # only the start: e.g. theta = pi/2, the reference model's singularity
            difference = f"not comparable (the {name} replay did not fly)"
        lines.append(f"  largest {FLIGHT_PLANT}/{name} difference in body velocity: {difference}")
    lines.extend(f"  {note}" for note in replay_notes)
    saturated = saturation_share(trajectory)
    lines.append("  samples saturated: " + ", ".join(f"{name} {format_share(share)}" for name, share in saturated.items()))
    if trajectory.mission is not None:
        lines.extend(mission_lines(trajectory, args))
    if plan is not None:
        lines.extend(f"  {line}" for line in summary_lines(trajectory))
    _print("\n".join(lines))  # before the file and any viewer, so that neither can keep it back
    if target is None:
        return 0
    from mjheli.recording.flight_recording import save_recording  # rerun's import takes 0.3 s: paid after the flight, not before

    try:
        path = save_recording(trajectory, replays, target, description="\n".join(lines), params=params)
    except RecordingError as error:
        print(f"mjheli fly: {error}; no recording was written{_older(target)}", file=sys.stderr)
        return 1
    _print(f"  recording: {path}  ({viewer.how_to_open(path)})")
    try:
        if args.connect is not None:
            viewer.send(path, args.connect)
            _print(f"  viewer: sent to {args.connect}")
        elif args.spawn:
            _print(f"  viewer: {viewer.open_recording(path)}")
    except ViewerError as error:
        print(f"mjheli fly: {error}; the flight is saved in {path}", file=sys.stderr)
    return 0


def _controller(args: argparse.Namespace):
    """The --controller of a command, made for its --params: an error is the command's one line, exit 2."""
    try:
        controller = make_controller(args.controller, args.params)
        return checked_controller(controller, make_plant(FLIGHT_PLANT, args.params).timestep)
    except InputError as error:
        args.parser.error(f"argument --controller: {error}")


def _waypoints(args: argparse.Namespace, square_start=(0.0, 0.0, 0.0)) -> Waypoints | None:
    """The position task of `mjheli fly`: --hold, --waypoints or --square (points relative to the
    origin, where the flight starts unless it takes off; a square from `square_start`), flown at
    --speed and --limit, turning to --heading; an error names the option."""
    if args.hold is None and args.waypoints is None and args.square is None:
        for option, value, what in (("--speed", args.speed, "the speed along a path"), ("--heading", args.heading, "the heading to hold"),
                                    ("--turn-at", args.turn_at, "the time of the turn"),
                                    ("--limit", args.limit, "a limit of the path's reference"),
                                    ("--face-course", args.face_course or None, "facing the course")):
            if value is not None:
                raise InputError(f"argument {option}: {what} needs --hold, --waypoints or --square")
        return None
    options = {"speed": Waypoints.speed if args.speed is None else args.speed, "face_course": args.face_course}
    if args.face_course and args.heading is not None:
        raise InputError("argument --face-course: the heading follows the course, so --heading cannot be held besides")
    try:
        if args.heading is not None:
            options["heading"] = checked_heading(args.heading)
    except InputError as error:
        raise InputError(f"argument --heading: {error}") from None
    if args.turn_at is not None:
        if args.heading is None:
            raise InputError("argument --turn-at: the time of the turn needs --heading, the heading to turn to")
        if not args.turn_at >= 0.0:
            raise InputError(f"argument --turn-at: the turn's start time must not be negative, got {args.turn_at:g} s")
        options["turn_time"] = args.turn_at
    try:
        options["limits"] = GuidanceLimits(**dict(args.limit or ()))
    except InputError as error:
        raise InputError(f"argument --limit: {error}") from None
    try:
        if args.hold is not None:
            return Waypoints.hold(args.hold, **options)
        if args.waypoints is not None:
            return Waypoints(args.waypoints, **options)
        return Waypoints.square(args.square, square_start, **options)
    except InputError as error:
        option = "--hold" if args.hold is not None else "--waypoints" if args.waypoints is not None else "--square"
        raise InputError(f"argument {option}: {error}") from None


def _plan(args: argparse.Namespace) -> FlightPlan | None:
    """The take-off and landing of `mjheli fly`: --mission's file, or --takeoff and --land around
    --hold, --waypoints or --square; None without them. An error names the option."""
    if args.mission is not None:
        given = [option for option, value in (("--takeoff", args.takeoff), ("--land", args.land or None), ("--hold", args.hold),
                                              ("--waypoints", args.waypoints), ("--square", args.square)) if value is not None]
        if given:
            raise InputError(f"argument --mission: the file holds the whole flight; leave out {', '.join(given)}")
        try:
            return _checked_plan(args, load_mission(args.mission, args.height))
        except InputError as error:
            raise InputError(f"argument --mission: {error}") from None
    if args.takeoff is None and not args.land:
        return None
    try:
        takeoff = None if args.takeoff is None else TakeOff(args.takeoff)
    except InputError as error:
        raise InputError(f"argument --takeoff: {error}") from None
    waypoints = _waypoints(args, (0.0, 0.0, args.height - args.takeoff - SKID_DEPTH) if takeoff else (0.0, 0.0, 0.0))
    return _checked_plan(args, FlightPlan(takeoff, waypoints, 0.0, Landing() if args.land else None))


def _checked_plan(args: argparse.Namespace, plan: FlightPlan) -> FlightPlan:
    """A plan whose start fits the other options: a take-off starts on the ground, not from --case or --offset."""
    if plan.takeoff is not None and (args.case is not None or args.offset):
        raise InputError(f"argument {'--case' if args.case is not None else '--offset'}: a take-off starts resting on the ground")
    return plan


def _plan_duration(args: argparse.Namespace, plan: FlightPlan) -> float:
    """--duration, or what the plan takes at most (`planned_duration`) in whole seconds."""
    if args.duration is not None:
        return args.duration
    start = resting_state(args.height) if plan.takeoff is not None else trim(args.params).state
    limits = args.params.input_limits
    seconds = planned_duration(plan, start[POSITION], 0.0, args.height, tuple(limits[2]))
    if not seconds <= MAX_DURATION:
        raise InputError(f"the mission takes {seconds:.6g} s, more than the {MAX_DURATION:g} s of a flight; shorten it")
    return float(math.ceil(seconds))


def _fly_duration(args: argparse.Namespace, waypoints: Waypoints | None) -> float:
    """--duration, or its default: for --waypoints and --square the time the reference takes along
    the path (from the start, the origin, stopping at each corner), plus SETTLING_TIME, in whole seconds."""
    if args.duration is not None:
        return args.duration
    if waypoints is None or args.hold is not None:
        return DEFAULT_DURATION
    length = float(np.linalg.norm(waypoints.points[0]) + waypoints.leg_lengths.sum())
    seconds = Guidance(waypoints, np.zeros(3), 0.0).path_duration + SETTLING_TIME  # inf where a limit is tiny
    if not seconds <= MAX_DURATION:
        raise InputError(f"the path is {length:g} m long: at up to {waypoints.speed:g} m/s, within the --limit values and with "
                         f"{SETTLING_TIME:g} s to settle it takes {seconds:.6g} s, "
                         f"more than the {MAX_DURATION:g} s of a flight; fly faster, raise the limits, or give --duration")
    return float(math.ceil(seconds))


def _conditions(args: argparse.Namespace) -> Conditions | None:
    """Wind, turbulence and servos of `mjheli fly`, or None for the report's still air and instant
    servos; either way their figures and --height are checked."""
    north, east, down = args.wind or (0.0, 0.0, 0.0)
    try:
        wind = Wind(north, east, down, reference_height=args.wind_height, shear_exponent=args.wind_shear)
    except InputError as error:
        raise InputError(f"argument --wind, --wind-height or --wind-shear: {error}") from None
    turbulence = None
    if args.turbulence is not None:
        turbulence = Turbulence(None if args.turbulence == "wind" else args.turbulence, seed=args.turbulence_seed)
    try:
        conditions = Conditions(wind=wind, turbulence=turbulence, servos=args.servos, height=args.height)
    except InputError as error:
        raise InputError(f"argument --height: {error}") from None
    return None if args.wind is None and args.turbulence is None and args.servos is None else conditions


def mission_lines(trajectory, args: argparse.Namespace) -> list[str]:
    """The summary lines of a flight in real conditions: what it met, and how well it kept its path."""
    mission = trajectory.mission
    conditions = mission.conditions
    wind = conditions.wind
    parts = [f"wind ({wind.north:g}, {wind.east:g}, {wind.down:g}) m/s at {wind.reference_height:g} m"]
    if conditions.turbulence is not None:
        severity = conditions.turbulence.severity
        what = f"{severity} turbulence" if severity else f"turbulence from the wind (W20 {conditions.wind_at_20_ft:.3g} m/s)"
        parts.append(f"{what} (seed {conditions.turbulence.seed})")
    parts.append(f"sensors {mission.sensors}" + ("" if mission.sensors == "ideal" else f" (seed {args.sensor_seed})"))
    if conditions.servos is not None:
        parts.append(f"servos {conditions.servos.time_constant:g} s lag, {conditions.servos.full_travel_time:g} s full travel")
    lines = ["  conditions: " + ", ".join(parts)]
    if mission.waypoints is not None:
        error = path_error(trajectory.state[:, :3], mission.waypoints)
        what = "hold error" if len(mission.waypoints) == 1 else "cross-track error"
        lines.append(f"  {what}: 95th percentile {np.percentile(error, 95):.2f} m, largest {error.max():.2f} m "
                     f"(horizontal, true position)")
    if mission.faults:
        lines.append("  faults: " + ", ".join(fault.label for fault in mission.faults))
    for event in mission.events:
        delay = "" if math.isnan(event.delay) else f" ({event.delay:.2f} s after the onset)"
        lines.append(f"  event at t = {event.time:.2f} s: {event.text}{delay}")
    return lines


def _older(target: Path) -> str:
    """The end of the sentence "no recording was written": what became of an older file there."""
    return f"; the older {target} was left untouched" if target.exists() else ""


def _scenarios(args: argparse.Namespace) -> int:
    plants = tuple(PLANTS) if args.plant == "both" else (args.plant,)
    controllers = () if args.controller is None else (_controller(args),)
    design = args.design or ("derived" if args.controller is None else None)
    designs = tuple(DESIGNS) if design == "all" else () if design is None else (design,)
    results = run_scenarios(
        cases=args.cases or tuple(SCENARIOS), plants=plants, designs=designs,
        duration=args.duration, progress=ProgressBar(), params=args.params, controllers=controllers,
    )
    _print(json.dumps([dataclasses.asdict(r) for r in results], indent=2) if args.json else format_table(results))
    return 0


def _campaign_envelope(args: argparse.Namespace) -> Envelope:
    base = load_envelope(args.envelope) if args.envelope is not None else Envelope(start={}) if args.mission else Envelope()
    return Envelope(start={**base.start, **dict(args.ranges)}, parameters={**base.parameters, **dict(args.spreads)},
                    conditions={**base.conditions, **dict(args.conditions)})


_SCHEDULER = re.compile(r"(?:(?:tcp|tls|ws|wss|ucx)://)?(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(?P<port>[0-9]{1,5})")


def _scheduler_address(text: str) -> str:
    """A Dask scheduler's address for argparse: [SCHEME://]HOST:PORT, checked before anything flies."""
    match = _SCHEDULER.fullmatch(text)
    if not match or not 0 < int(match["port"]) < 65536:
        raise argparse.ArgumentTypeError(f"expected a Dask scheduler's address such as tcp://HOST:8786 (tcp, tls, ws, wss or "
                                         f"ucx, a port from 1 to 65535), got {text!r}")
    return text


def _dask_client(address: str):
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs dask.distributed: pip install 'mjheli[dask]'") from None
    try:
        return Client(address, timeout=DASK_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as error:
        raise InputError(f"cannot reach the Dask scheduler at {address} within {DASK_TIMEOUT_S:g} s: {error}") from None


def _close_client(client) -> None:
    """Close a Dask client; one that lost its scheduler without Dask's own error line at the end
    (the campaign's line says so already)."""
    logger = logging.getLogger("distributed.client")
    disabled = logger.disabled
    logger.disabled = disabled or client.status != "running"
    try:
        client.close()
    finally:
        logger.disabled = disabled


def _campaign_directories(args: argparse.Namespace) -> None:
    """Refuse, before anything flies, an --out file and --figures and --record-worst directories that
    cannot be written, and --figures without matplotlib."""
    if args.figures is not None and importlib.util.find_spec("matplotlib") is None:
        raise InputError('--figures needs matplotlib: pip install "mjheli[figures]"')
    try:
        check_target(args.out, "the results")
    except RecordingError as error:
        raise InputError(f"--out: {error}") from None
    for option, directory, what in (("--figures", args.figures, "the figures"), ("--record-worst", args.record_worst, "the recordings")):
        if directory is not None:
            try:
                check_directory(directory, what)
            except RecordingError as error:
                raise InputError(f"{option}: {error}") from None


def _one_line(shown, category, command: str):
    """A `warnings.showwarning` that prints warnings of `category` (a class or a tuple of them) as one
    line of `mjheli COMMAND` on stderr, and any other as `shown` does."""

    def show(message, kind, filename, lineno, file=None, line=None):
        if issubclass(kind, category):
            print(f"mjheli {command}: {message}", file=sys.stderr)
        else:
            shown(message, kind, filename, lineno, file, line)
    return show


def _campaign(args: argparse.Namespace) -> int:
    from mjheli.campaigns.campaign import Campaign, CampaignWarning, partial_directory, run_campaign
    from mjheli.campaigns.report import format_detection, format_summary, format_worst, record_worst, summarise, worst_flights
    from mjheli.flights.closed_loop import fly_batch_kernel

    if args.mission is not None:
        for option, given in (("--range", args.ranges), ("--figures", args.figures)):
            if given:
                what = ("starts at rest on its skids: start offsets do not apply" if option == "--range" else
                        "has no start offsets to map the flights over")
                args.parser.error(f"argument {option}: a mission campaign {what}; leave out {option}")
    try:
        designs = args.design or (() if args.controller else None)  # --controller alone: no design besides
        chosen = {} if designs is None else {"designs": (*designs, *(args.controller or ()))}
        campaign = Campaign(flights=args.flights, seed=args.seed, sampler=args.sampler, envelope=_campaign_envelope(args),
                            duration=args.duration, cross_check=args.cross_check, chunk_size=args.chunk_size,
                            params=args.params, turbulence=args.turbulence, sensors=args.sensors, servos=args.servos,
                            height=args.height, mission=args.mission, fault=args.fault, **chosen)
    except MjheliError as error:
        args.parser.error(str(error))
    try:  # where the results go is an argument like the others: a bad one exits 2
        _campaign_directories(args)
    except InputError as error:
        print(f"mjheli campaign: {error}; nothing was flown", file=sys.stderr)
        return 2
    try:
        client = _dask_client(args.scheduler) if args.scheduler else None
    except InputError as error:
        print(f"mjheli campaign: {error}; nothing was flown", file=sys.stderr)
        return 1
    if not campaign.real_conditions and compile_notice() is None:  # main() said nothing: other commands' kernels are cached
        notice = compile_notice(kernel=fly_batch_kernel)
        if notice:
            print(notice, file=sys.stderr)
    started = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always", CampaignWarning)
            warnings.simplefilter("always", ConditionsWarning)
            warnings.showwarning = _one_line(warnings.showwarning, (CampaignWarning, ConditionsWarning), "campaign")
            table = run_campaign(campaign, args.out, client=client)
    except KeyboardInterrupt:
        print(f"mjheli campaign: interrupted; the finished chunks are kept in {partial_directory(Path(args.out))}; "
              "run the same command again to resume", file=sys.stderr)
        return 130
    except InputError as error:  # a flight's parameters or a design refused, before anything was written
        args.parser.error(str(error))
    except MjheliError as error:
        print(f"mjheli campaign: {error}", file=sys.stderr)
        return 1
    finally:
        if client is not None:
            _close_client(client)
    lines = [f"mjheli campaign: {campaign.flights} flights x {len(campaign.designs)} design(s), {campaign.duration:g} s each, "
             f"{campaign.sampler} seed {campaign.seed}; {time.perf_counter() - started:.1f} s; results in {args.out}",
             "", format_summary(summarise(table))]
    if campaign.fault is not None:
        lines += ["", f"sensor faults ({campaign.fault.label}):", format_detection(table)]
    for design in campaign.designs:
        worst = worst_flights(table, args.worst, design)
        if args.worst:
            lines += ["", f"worst flights, {design} design:", format_worst(worst)]
        if args.record_worst is not None:
            lines += record_worst(worst, campaign, args.record_worst)
    if args.figures is not None:
        from mjheli.campaigns.figures import write_figures

        lines += ["", "figures:"] + [f"  {path}" for path in write_figures(table, args.figures)]
    _print("\n".join(lines))
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    notice = compile_notice()
    if notice:
        print(notice, file=sys.stderr)
    try:
        return args.run(args)
    except KeyboardInterrupt:  # `campaign` says first what it keeps for a resume
        print(f"mjheli {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
