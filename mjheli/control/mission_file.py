"""Mission files (models/missions/*.toml): a `FlightPlan` written down, read and checked before anything flies.

A mission is a list of `[[phase]]` tables, each with a `kind`, in the order take-off, path,
hold, land (each at most once, any of them left out):

    [[phase]]
    kind = "takeoff"        # height [m, the skids over the ground]; climb_speed, acceleration, ramp_rate
    height = 5.0
    [[phase]]
    kind = "square"         # side [m], flown north, east, south, west from where the phase begins; speed
    side = 20.0
    [[phase]]               # or kind = "waypoints": points = [[north, east, height over ground], ...] [m]; speed
    kind = "hold"           # duration [s]
    duration = 3.0
    [[phase]]
    kind = "land"           # point = [north, east] [m] (default: below the start); descent_speed,
                            # touchdown_speed, flare_height, slow_height, settle_time, ramp_rate,
                            # wait_height, calm_speed, patience

Heights are the skids' over the ground, which lies the flight's `Conditions.height` below z = 0
(`mjheli fly --height`). Every point lies within `MAP_SIZE` of the origin (the map). Any other
kind, a field a kind does not have, a missing one, or the phases out of order is refused with one
line naming the file, the phase and what to do.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from mjheli.control.guidance import Waypoints
from mjheli.control.phases import SKID_DEPTH, FlightPlan, Landing, TakeOff
from mjheli.errors import InputError, MjheliError

ORDER = ("takeoff", "path", "hold", "land")  # the order of the phases in a file
KINDS = {  # kind: (its place in ORDER, required fields, optional fields)
    "takeoff": ("takeoff", ("height",), ("climb_speed", "acceleration", "ramp_rate")),
    "square": ("path", ("side",), ("speed",)),
    "waypoints": ("path", ("points",), ("speed",)),
    "hold": ("hold", ("duration",), ()),
    "land": ("land", (), ("point", "descent_speed", "touchdown_speed", "flare_height", "slow_height", "settle_time", "ramp_rate",
                          "wait_height", "calm_speed", "patience")),
}


def load_mission(path: str | Path, ground: float) -> FlightPlan:
    """The plan of the mission file at `path` over a ground at NED z `ground` [m]: the file's heights
    over the ground become NED z, the square starts where the take-off ends (or at the origin)."""
    return mission_plan(read_mission(path), ground, path)


def read_mission(path: str | Path) -> str:
    """The text of the mission file at `path`; InputError, naming it, where it cannot be read."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"cannot read the mission file {path}: {getattr(error, 'strerror', None) or error}") from None


def mission_plan(text: str, ground: float, path: str | Path) -> FlightPlan:
    """The plan of a mission file's `text` (read from `path`, which the errors name), as `load_mission`."""
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise InputError(f"the mission file {path} is not valid TOML: {error}") from None
    extra = sorted(set(document) - {"phase"})
    phases = document.get("phase")
    if extra or not isinstance(phases, list) or not phases:
        what = f"has {', '.join(repr(key) for key in extra)} besides" if extra else "has no"
        raise InputError(f"the mission file {path} {what} [[phase]] tables: a mission is a list of them, each with a kind "
                         f"({', '.join(KINDS)})")
    found: dict[str, tuple[str, dict, str]] = {}
    for number, table in enumerate(phases, start=1):
        where = f"{path}, phase {number}"
        if not isinstance(table, dict) or table.get("kind") not in KINDS:
            kind = table.get("kind") if isinstance(table, dict) else table
            raise InputError(f"{where}: unknown phase kind {kind!r}; the kinds are {', '.join(KINDS)}")
        kind = table["kind"]
        place, required, optional = KINDS[kind]
        fields = {key: value for key, value in table.items() if key != "kind"}
        missing = [name for name in required if name not in fields]
        unknown = sorted(set(fields) - set(required) - set(optional))
        if missing or unknown:
            problem = f"misses {', '.join(missing)}" if missing else f"has no field {', '.join(repr(name) for name in unknown)}"
            raise InputError(f"{where} ({kind}) {problem}; a {kind} phase takes {', '.join((*required, *optional))}")
        if place in found or any(ORDER.index(place) < ORDER.index(other) for other in found):
            raise InputError(f"{where} ({kind}): the phases come in the order {', '.join(ORDER)}, each at most once")
        found[place] = (kind, fields, where)
    try:
        return _plan(found, ground)
    except MjheliError as error:
        raise InputError(f"{path}: {error}") from None


def _plan(found: dict, ground: float) -> FlightPlan:
    takeoff = TakeOff(**found["takeoff"][1]) if "takeoff" in found else None
    top = np.zeros(3) if takeoff is None else np.array([0.0, 0.0, ground - takeoff.height - SKID_DEPTH])
    waypoints = None
    if "path" in found:
        kind, fields, _ = found["path"]
        options = {"speed": fields["speed"]} if "speed" in fields else {}
        if kind == "square":
            waypoints = Waypoints.square(fields["side"], top, **options)
        else:
            points = _points(fields["points"])
            waypoints = Waypoints(np.c_[points[:, :2], ground - points[:, 2] - SKID_DEPTH], **options)
    hold = found["hold"][1]["duration"] if "hold" in found else 0.0
    landing = Landing(**found["land"][1]) if "land" in found else None
    return FlightPlan(takeoff, waypoints, hold, landing)


def _points(points) -> np.ndarray:
    try:
        array = np.array(points, dtype=float)
    except (TypeError, ValueError):
        array = np.empty(0)
    if array.ndim != 2 or array.shape[1] != 3 or not len(array) or not np.isfinite(array).all():
        raise InputError(f"waypoints must be [north, east, height over the ground] rows in m, got {points!r}")
    if not (array[:, 2] > 0.0).all():
        raise InputError(f"a waypoint's height over the ground must be positive, got {array[:, 2].min():g} m")
    return array
