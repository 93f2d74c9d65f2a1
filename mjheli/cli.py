"""The `mjheli` command: `mjheli fly` (the main job) and `mjheli scenarios` (Table 11.5)."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import math
import operator
import os
import sys
from pathlib import Path

from . import viewer
from .compiled import KERNEL_CACHE, cache_is_cold
from .controller import HoverController
from .design import DESIGNS
from .errors import InputError, MjheliError, RecordingError, ReplayDivergedError, ViewerError
from .files import check_target
from .flight import checked_duration, fly, initial_state, largest_velocity_difference, replay, saturation_share, time_to_hover
from .plants import PLANTS, make_plant
from .scenario_table import format_table, run_scenarios
from .scenarios import SCENARIOS
from .state import STATE_NAMES
from .trajectory import Trajectory

DEFAULT_CASE = 8  # phi = theta = psi = pi/4: a recovery that moves every axis
DEFAULT_RECORDING = "mjheli-fly.rrd"
FLIGHT_PLANT = "mujoco"  # `mjheli fly` flies here and replays the inputs on the other plants


class ProgressBar:
    """A one-line progress bar on stderr; silent when stderr is not a terminal."""

    def __init__(self, stream=sys.stderr, width: int = 30):
        self.stream = stream
        self.width = width
        self.live = stream.isatty()

    def __call__(self, done: int, total: int, label: str) -> None:
        if not self.live:
            return
        filled = self.width * done // max(total, 1)
        self.stream.write(f"\r[{'#' * filled}{'.' * (self.width - filled)}] {done}/{total} {label:<40}")
        if done == total:
            self.stream.write("\n")
        self.stream.flush()


def _number(text: str) -> float:
    """A finite number written as arithmetic on literals and pi, e.g. "pi/4" or "-0.2"."""
    operators = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}

    def value(node: ast.AST) -> float:
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id == "pi":
            return math.pi
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            return -value(node.operand) if isinstance(node.op, ast.USub) else value(node.operand)
        if isinstance(node, ast.BinOp) and type(node.op) in operators:
            return operators[type(node.op)](value(node.left), value(node.right))
        raise ValueError("only numbers, pi and + - * / are allowed")

    try:
        number = value(ast.parse(text, mode="eval").body)
    except (SyntaxError, ValueError, ZeroDivisionError) as error:
        raise argparse.ArgumentTypeError(f"cannot read {text!r} as a number: {error}") from None
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return number


def _offset(text: str) -> tuple[str, float]:
    """NAME=VALUE for an initial offset from hover, e.g. phi=pi/4."""
    name, sep, value = text.partition("=")
    if not sep or name not in STATE_NAMES:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE with NAME one of {', '.join(STATE_NAMES)}, got {text!r}")
    return name, _number(value)


class _Offsets(argparse.Action):
    """Collects repeated --offset NAME=VALUE; a name given twice is an error, not a silent overwrite."""

    def __call__(self, parser, namespace, value, option_string=None):
        offsets = list(getattr(namespace, self.dest) or [])
        if value[0] in dict(offsets):
            raise argparse.ArgumentError(self, f"{value[0]} is given more than once")
        setattr(namespace, self.dest, [*offsets, value])


def duration_argument(text: str) -> float:
    """A flight duration for argparse: finite, and a whole number of controller samples."""
    try:
        return checked_duration(float(text))
    except (ValueError, InputError) as error:
        raise argparse.ArgumentTypeError(f"{text!r}: {error}") from None


def _viewer_url(text: str) -> str:
    """A rerun viewer URL for argparse, checked before the flight rather than after it."""
    try:
        viewer.address(text)
    except ValueError as error:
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
        raise argparse.ArgumentTypeError(f"cases must be a comma-separated list such as 1,4,10, got {text!r}") from None
    unknown = [case for case in cases if case not in SCENARIOS]
    if unknown:
        raise argparse.ArgumentTypeError(f"no such case(s) {unknown}: Table 11.5 has cases 1-10")
    return cases


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mjheli", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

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
    start.add_argument("--case", type=int, choices=range(1, 11), default=None, metavar="N",
                       help=f"Table 11.5 case 1-10 (default {DEFAULT_CASE})")
    start.add_argument("--offset", type=_offset, action=_Offsets, metavar="NAME=VALUE",
                       help="custom initial offset from hover, repeatable, e.g. --offset phi=pi/4 --offset u=3")
    fly.add_argument("--design", choices=tuple(DESIGNS), default="derived", help="controller design")
    fly.add_argument("--duration", type=duration_argument, default=20.0, help="seconds to fly (default 20)")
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
    scenarios.add_argument("--design", choices=(*DESIGNS, "both"), default="derived",
                           help="controller design: the report's matrices (paper), ours (derived) or both "
                           "(default derived)")
    scenarios.add_argument("--duration", type=duration_argument, default=30.0, help="seconds per case (default 30)")
    scenarios.add_argument("--cases", type=_cases, default=None, metavar="LIST", help="e.g. 1,4,10 (default all)")
    scenarios.add_argument("--json", action="store_true",
                           help="print one JSON array of objects instead of the table, one object per case, "
                           "plant and design")
    return parser


def _replays(trajectory: Trajectory) -> tuple[dict, list[str]]:
    """The flight's inputs replayed on the other plants: {plant: states}, each up to where it
    stopped following the flight, and the summary's lines about those that stopped early."""
    replays, notes = {}, []
    for name in PLANTS:
        if name != FLIGHT_PLANT:
            try:
                replays[name] = replay(make_plant(name), trajectory)
            except ReplayDivergedError as error:  # an Euler singularity, or the open-loop replay drifted away
                replays[name] = error.states
                last = trajectory.time[len(error.states) - 1]
                notes.append(f"{name} model recorded up to t = {last:g} s only: {error}")
    return replays, notes


def _fly(args: argparse.Namespace) -> int:
    if args.headless and (args.spawn or args.connect is not None or args.save is not None):
        args.parser.error("--headless records nothing; it cannot be combined with --save, --spawn or --connect")
    target = None
    if not args.headless:
        try:
            target = check_target(DEFAULT_RECORDING if args.save is None else args.save)
        except RecordingError as error:
            print(f"mjheli fly: {error}; nothing was flown", file=sys.stderr)
            return 1
    if args.offset:
        offsets, scenario, label = dict(args.offset), None, ", ".join(f"{k} = {v:g}" for k, v in args.offset)
    else:
        scenario = SCENARIOS[args.case or DEFAULT_CASE]
        offsets, label = scenario.offsets, f"case {scenario.case}: {scenario.description}"
    start = initial_state(offsets)
    controller = HoverController(design=args.design)
    case = scenario.case if scenario is not None else None
    try:
        trajectory = fly(make_plant(FLIGHT_PLANT), controller, start, duration=args.duration, scenario=case)
    except MjheliError as error:
        print(f"mjheli fly: the {FLIGHT_PLANT} flight failed: {error}", file=sys.stderr)
        if target is not None:
            print(f"mjheli fly: no recording was written{_older(target)}", file=sys.stderr)
        return 1
    replays, replay_notes = _replays(trajectory)

    hover = time_to_hover(trajectory)
    lines = [f"mjheli fly: {label}, {args.design} design, {trajectory.time[-1]:g} s on the MuJoCo plant"]
    lines.append(f"  time to hover: {'never' if hover is None else f'{hover:.2f} s'}"
                 + (f" (report: {scenario.report_time_s:g} s)" if scenario else ""))
    for name, states in replays.items():
        difference = largest_velocity_difference(trajectory.state[: len(states)], states)
        lines.append(f"  largest {FLIGHT_PLANT}/{name} difference in body velocity: {difference:.3g} m/s")
    lines.extend(f"  {note}" for note in replay_notes)
    saturated = saturation_share(trajectory)
    lines.append("  samples saturated: " + ", ".join(f"{name} {format_share(share)}" for name, share in saturated.items()))
    _print("\n".join(lines))  # before the file and any viewer, so that neither can keep it back
    if target is None:
        return 0
    from .recording import save_recording  # rerun's import takes 0.3 s: paid after the flight, not before

    try:
        path = save_recording(trajectory, replays, target, description="\n".join(lines))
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


def _older(target: Path) -> str:
    """The end of the sentence "no recording was written": what became of an older file there."""
    return f"; the older {target} was left untouched" if target.exists() else ""


def _scenarios(args: argparse.Namespace) -> int:
    plants = tuple(PLANTS) if args.plant == "both" else (args.plant,)
    designs = tuple(DESIGNS) if args.design == "both" else (args.design,)
    results = run_scenarios(
        cases=args.cases or tuple(SCENARIOS), plants=plants, designs=designs,
        duration=args.duration, progress=ProgressBar(),
    )
    _print(json.dumps([dataclasses.asdict(r) for r in results], indent=2) if args.json else format_table(results))
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if cache_is_cold():
        print(f"mjheli: compiling the physics kernels, once for this machine (about 15 s; cached in {KERNEL_CACHE})",
              file=sys.stderr)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
