"""rerun recording of a flight: both models' poses in 3D, their signals, the inputs and a blueprint;
and writing it to a file that is either complete or not there (`save_recording`).

World frame: MuJoCo's z-up world (x, -y, -z of the NED earth frame) with the body frame FLU, so
the viewer's up is up (docs/model.md section 1). Every trajectory is labelled by the plant that
flew it (`mjheli.plants.registry.PLANTS`: "mujoco", "reference"): the closed-loop flight and any open-loop
replays of its inputs on other plants. Entities, with <plant> that name:

    description                              markdown summary of the run (static)
    events                                   where a replay stopped following the flight, and what the
                                             fault monitor found (TextLog)
    world                                    RIGHT_HAND_Z_UP (static)
    world/<plant>                            pose of that plant's helicopter
    world/<plant>/body, /boom, /label        airframe and the plant's name (static, FLU)
    world/<plant>/main_rotor                 disc of radius R at the hub, tilted with the TPP
    world/<plant>/thrust                     main-rotor force from the hub (hover thrust draws 1 m)
    world/<plant>/tail_rotor                 tail-rotor force at x_b = -l_t (pedal limit draws 2 R)
    world/path/<plant>                       flown path (static; the flight's shaded by time)
    signals/<quantity>/<plant>               the state by layout.QUANTITIES (states tab), the rotor by
                                             `ROTOR_GROUPS` (rotor tab), at every sample
    signals/<quantity>/<replay>_dots         a replay's, as shown: dots at every DOT_EVERY-th sample
    signals/difference/<quantity>/<replay>   flight - replay, per state quantity
    signals/inputs/<input>/applied           what the plant got, per input of INPUT_NAMES
    signals/inputs/<input>/commanded         the controller's output, raw (not shown)
    signals/inputs/<input>/commanded_shown   the same clipped to the limits +- COMMANDED_MARGIN ranges
    signals/inputs/<input>/{lower,upper}     saturation limits (the parameter file's Table 9.1)
    signals/{estimate,measurement}/<quantity> the controller's estimate and measured outputs
  a flight in real conditions (`mjheli.flights.mission`) adds, where there is something to show:
    world/wind, signals/conditions/wind      the air's velocity (an arrow of 0.2 m per m/s at the
                                             helicopter), where the air moves
    signals/conditions/wind_rotation         turbulence's rotation, where there is some
    signals/sensors/<sensor>/{measured,true} gyro, compass, GPS position and velocity against the
                                             truth; the accelerometer's specific force (sensors
                                             that are not ideal)
    signals/navigation/<quantity>/{estimated,true}  the navigation filter (sensors that are not ideal)
    signals/faults/<channel>                 1 while an injected sensor fault acts on that channel, else 0
    world/path/waypoints, world/path/target  the path to fly and the reference point on it (waypoints)
    world/path/hold_error                    a hold's circle of the 95th percentile horizontal error
    signals/guidance/hold/{distance,p95}     a hold's horizontal distance from the point, and its 95th percentile
    hold/{path,p95,largest,point}            a hold seen from above (2D, m from the point, north up)
    signals/guidance/asked_velocity          what the position loop asked of the hover controller
  a flight over a ground (its Mission's conditions.height, `mjheli.plants.ground`) adds:
    world/ground                             the ground: a flat plane at its height under the paths (static), GROUND_MARGIN
                                             and their top's height over the ground beyond them
    world/ground/contacts                    the ground's force on the helicopter at each skid contact (Arrows3D, world
                                             frame: a contact's share of the weight, m g / LOADED_CONTACTS, draws
                                             CONTACT_ARROW m), at every sample, none where nothing touches
    signals/ground/height_over_ground        the skids' lowest point over the ground [m] (ground tab)
    signals/ground/contact_force             the ground's normal force on the skids, summed [N]
    signals/ground/ground_effect             the rotor's thrust in ground effect over free air's [ratio], 1 in free air
    signals/ground/phase                     a take-off's or landing's phase, its index in PHASE_NAMES (steps)

The blueprint (`mjheli.recording.layout`) has a panel for exactly what was logged, one unit each.
Signals keep the state's units and frames (SI, NED, rad). Time series go out as whole columns on
the `sim_time` timeline (seconds); styles are static. A replay that stopped following the flight
is drawn up to its last good sample.

A file is written whole or not at all: the recording is encoded in memory, written to a temporary
file beside the target, read back and only then renamed onto the target. A full disk, a crash or
a kill leaves at most a hidden `.NAME.*.part` file, never a truncated NAME, and never loses the
previous NAME.
"""

from __future__ import annotations

import itertools
import math
import warnings
from pathlib import Path

import numpy as np
import rerun as rr
import rerun_bindings
from rerun.chunk import RrdReader
from rerun.error_utils import RerunWarning

from mjheli.control.guidance import path_error
from mjheli.control.phases import PHASE_NAMES
from mjheli.errors import RecordingError
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.frames import body_to_earth, euler_to_quaternion, flip_yz, quaternion_ned_to_mujoco, quaternion_to_euler, rotate
from mjheli.physics.params import R50, Params
from mjheli.physics.rotor import evaluate_rotor, tail_rotor
from mjheli.physics.state import (
    BETA_1C,
    BETA_1S,
    BETA_CR1C,
    BETA_CR1S,
    EULER,
    INPUT_NAMES,
    MEASUREMENT_NAMES,
    N_STATES,
    POSITION,
    PSI,
    R_FB,
    RATES,
    STATE_NAMES,
    U_COL,
    U_LAT,
    U_LONG,
    U_PED,
    VELOCITY,
    WIND_NAMES,
    P,
    Q,
    R,
    U,
    V,
    W,
)
from mjheli.plants.ground import LOADED_CONTACTS
from mjheli.recording.files import check_target, replace_whole
from mjheli.recording.layout import (
    APPLIED_COLOR,
    COMMANDED_COLOR,
    COMMANDED_MARGIN,
    DOT_EVERY,
    DOT_SIZE,
    FLIGHT_WIDTH,
    HUES,
    LIMIT_COLOR,
    QUANTITIES,
    REPLAY_WIDTH,
    SERIES_WIDTH,
    STATE_TAB,
    Layout,
    blueprint,
    eye,
    input_units,
    series_key,
    tint,
)

APPLICATION_ID = "mjheli"
TIMELINE = "sim_time"
_WIND_SCALE = 0.2  # m of arrow per m/s of wind
ROTOR_GROUPS = {  # the rotor evaluated on each sample: (panel title, series, unit)
    "thrust": ("main-rotor thrust", ("T",), "N"),
    "flapping": ("main-rotor flapping", ("beta_1s", "beta_1c"), "rad"),
    "tail_rotor": ("tail-rotor thrust", ("T_TR",), "N"),
}
_FLIGHT_COLOR, _REPLAY_COLOR = (230, 120, 40, 255), (60, 120, 255, 255)  # the flight's helicopter orange, a replay's blue
_GHOST_SCALE = 1.15  # a replay's airframe is drawn this much larger, as a wireframe
_PATH_PIECES = 32  # the flight's path is shaded by time in this many pieces
ENCODE_TIMEOUT = 60.0  # s for rerun to encode a recording in memory; a 20 s flight takes about 0.05 s
# m of ground drawn beyond the paths each way, plus their top's height over it: the rotor disc (R = 1.5 m) stays
# over it, and the ground under a flight high up reaches out as far as the camera looks down at it
GROUND_MARGIN = 5.0
GROUND_COLOR, CONTACT_COLOR = (150, 150, 135), HUES[3]  # the ground a muted grey-green, the contact forces purple
CONTACT_ARROW = 0.5  # m drawn for one contact's share of the weight


def new_stream() -> rr.RecordingStream:
    """A RecordingStream of this application with no sink yet: rerun buffers what it gets in memory."""
    return rr.RecordingStream(APPLICATION_ID)


def arrow_scales(params: Params) -> tuple[float, float]:
    """(thrust, tail-rotor) arrow lengths per newton [m/N]: the hover thrust m g draws 1 m and the
    tail rotor's largest force (the pedal limit, or a blade-element tail rotor's thrust there in
    still air) draws the rotor diameter, whatever the helicopter."""
    pedal = max(abs(params.u_ped_min), abs(params.u_ped_max))
    largest = abs(tail_rotor(params.vector, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, pedal)[0]) if params.blade_element_tail_rotor else pedal
    return 1.0 / (params.m * params.g), 2.0 * params.R / largest


def save_recording(
    flight: Trajectory,
    replays: dict[str, np.ndarray] | None,
    path: str | Path,
    *,
    description: str = "",
    params: Params = R50,
) -> Path:
    """Write a flight (`log_flight`) to the .rrd file `path` whole or not at all; returns the file
    written. On any failure (RecordingError) the target keeps what it held and no temporary file
    is left."""
    target = check_target(path)
    stream = new_stream()
    memory = stream.binary_stream()
    try:
        log_flight(stream, flight, replays, description=description, params=params)
        data = memory.read(flush=True, flush_timeout_sec=ENCODE_TIMEOUT)
    finally:
        stream.disconnect()
    if not data:
        raise RecordingError(f"cannot write the recording {target}: rerun produced no data within {ENCODE_TIMEOUT:g} s")
    try:
        replace_whole(target, data, verify=_verify)
    except OSError as error:
        if isinstance(error, RecordingError):
            raise
        raise RecordingError(f"cannot write the recording {target}: {error.strerror or error}") from error
    return target


def _verify(path: str) -> None:
    """RecordingError unless `path` is a whole .rrd: its footer is there and every chunk decodes."""
    try:
        if not rerun_bindings.check_for_rrd_footer(path):
            raise RecordingError(f"the recording written to {path} has no footer: it is incomplete")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RerunWarning)
            for _ in RrdReader(path).store().stream():
                pass
    except (RuntimeError, ValueError) as error:
        raise RecordingError(f"the recording written to {path} does not read back: {error}") from error


def log_flight(
    stream: rr.RecordingStream | None,
    flight: Trajectory,
    replays: dict[str, np.ndarray] | None = None,
    *,
    description: str = "",
    params: Params = R50,
) -> Layout:
    """Log one flight and its blueprint to `stream` (None: rerun's current recording); returns the
    layout the blueprint was built from.

    `replays` maps a plant name to the (M, N_STATES) states of that plant flown open loop with
    `flight.applied`, at the flight's first M sample times, 1 <= M <= N (`mjheli.flights.flight.replay`,
    or the `states` of its ReplayDivergedError); each is drawn beside the flight, labelled by its
    plant, with its difference from the flight. A replay that stopped early (M < N) is kept up to
    there, and the sample where it stopped is marked in `events` and the description. `params`
    is the helicopter that flew: airframe, arrows, the input limits and the pedal's unit come from it.
    """
    rec = {"recording": stream}
    flown = np.asarray(flight.state, dtype=float)
    states = {flight.plant: flown}
    for name, replayed in (replays or {}).items():
        if name == flight.plant:
            raise ValueError(f"replays must be on other plants than the flight's ({flight.plant!r})")
        states[name] = np.asarray(replayed, dtype=float)
        rows = states[name].shape[0] if states[name].ndim == 2 else 0
        if states[name].ndim != 2 or states[name].shape[1] != flown.shape[1] or not 1 <= rows <= len(flown):
            raise ValueError(f"replays[{name!r}] must have shape (M, {flown.shape[1]}) with 1 <= M <= {len(flown)}, "
                             f"got {states[name].shape}")
    time = np.asarray(flight.time, dtype=float)
    applied = np.asarray(flight.applied, dtype=float)
    stopped = {name: len(s) for name, s in states.items() if len(s) < len(flown)}  # name -> rows kept
    layout = Layout()

    rr.log(
        "description",
        rr.TextDocument(_markdown(flight, list(states)[1:], stopped, description, params), media_type=rr.MediaType.MARKDOWN),
        static=True,
        **rec,
    )
    rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, **rec)

    pair = _pair(flight.plant, list(states)[1:])
    for model, state in states.items():
        replayed = model != flight.plant
        model_time = time[: len(state)]
        model_times = [rr.TimeColumn(TIMELINE, duration=model_time)]
        _log_pose(rec, layout, model_time, model, state, applied[: len(state)], params, replayed=replayed, pair=pair)
        for group in STATE_TAB:
            title, indices, unit = QUANTITIES[group]
            hidden = _log_model_series(rec, model_time, f"signals/{group}/{model}", state[:, indices], STATE_NAMES[indices], model,
                                       replayed=replayed)
            layout.add("states", f"signals/{group}", title, unit, key=series_key(STATE_NAMES[indices], pair), hidden=hidden)
        if replayed:
            difference = flown[: len(state)] - state
            for group in STATE_TAB:
                title, indices, unit = QUANTITIES[group]
                _log_series(rec, model_times, f"signals/difference/{group}/{model}", difference[:, indices],
                            STATE_NAMES[indices], f"{flight.plant} - {model}")
                layout.add("states", f"signals/difference/{group}", f"{title}, {flight.plant} - {model}", unit,
                           key=series_key(STATE_NAMES[indices]), below=f"signals/{group}")
    notes = [(time[rows], _stop_note(name, time, rows)) for name, rows in stopped.items()]
    if flight.mission is not None:
        notes += [(event.time, event.text + ("" if math.isnan(event.delay) else f" ({event.delay:.2f} s after the onset)"))
                  for event in flight.mission.events]
    if notes:
        rr.send_columns(
            "events",
            indexes=[rr.TimeColumn(TIMELINE, duration=[when for when, _ in notes])],
            columns=rr.TextLog.columns(text=[text for _, text in notes], level=[rr.TextLogLevel.WARN] * len(notes)),
            **rec,
        )

    times = [rr.TimeColumn(TIMELINE, duration=time)]
    _log_inputs(rec, layout, times, flight, params)
    _log_by_quantity(rec, layout, times, "estimate", flight.estimate, tuple(flight.estimate_names))
    _log_by_quantity(rec, layout, times, "measurement", flight.measurement, MEASUREMENT_NAMES)
    paths = [np.array([flip_yz(*row) for row in state[:, POSITION]]) for state in states.values()]
    if flight.mission is not None:
        paths.extend(_log_mission(rec, layout, times, flight))
    if ground_of(flight) is not None:
        _log_ground(rec, layout, times, flight, np.vstack(paths), params)
    rr.send_blueprint(blueprint(layout, eye(np.vstack(paths)), events=bool(notes), duration=float(time[-1])), **rec)
    return layout


def contact_scale(params: Params) -> float:
    """Contact-force arrow length per newton [m/N]: one of the LOADED_CONTACTS contacts' share of the
    weight m g draws CONTACT_ARROW, whatever the helicopter."""
    return CONTACT_ARROW * LOADED_CONTACTS / (params.m * params.g)


def ground_of(flight: Trajectory) -> float | None:
    """The NED height z [m] of the ground a flight flew over; None for a flight without one (no Mission, or one
    flown in no conditions)."""
    mission = flight.mission
    return None if mission is None or mission.conditions is None else mission.conditions.height


def _log_ground(rec: dict, layout: Layout, times: list, flight: Trajectory, paths: np.ndarray, params: Params) -> None:
    """The ground under a flight: a plane at its height covering `paths` (MuJoCo world) and a margin
    (GROUND_MARGIN), the contact forces as arrows from their points, and the ground tab's signals."""
    mission, height = flight.mission, -ground_of(flight)  # NED z down: MuJoCo's world z up
    layout.ground = height
    margin = GROUND_MARGIN + float(paths[:, 2].max()) - height
    (x0, y0), (x1, y1) = paths[:, :2].min(axis=0) - margin, paths[:, :2].max(axis=0) + margin
    corners = [[x0, y0, height], [x1, y0, height], [x1, y1, height], [x0, y1, height]]  # counter-clockwise from above
    rr.log("world/ground", rr.Mesh3D(vertex_positions=corners, triangle_indices=[[0, 1, 2], [0, 2, 3]],
                                     vertex_normals=[[0.0, 0.0, 1.0]] * 4, albedo_factor=GROUND_COLOR), static=True, **rec)
    touching = ~np.isnan(mission.contact_points[:, :, 0])  # (N, SKID_CONTACTS): which contacts each sample has
    to_world = np.array(flip_yz(1.0, 1.0, 1.0))  # NED -> MuJoCo's world, on whole columns
    rr.log("world/ground/contacts", rr.Arrows3D.from_fields(colors=[CONTACT_COLOR], radii=[0.025]), static=True, **rec)
    arrows = rr.Arrows3D.columns(origins=mission.contact_points[touching] * to_world,
                                 vectors=mission.contact_forces[touching] * to_world * contact_scale(params))
    rr.send_columns("world/ground/contacts", indexes=times, columns=arrows.partition(touching.sum(axis=1)), **rec)
    for name, values, title, unit, key in (
        ("height_over_ground", mission.height_over_ground, "height of the skids' lowest point over the ground", "m",
         "negative: pressed in"),
        ("contact_force", mission.skid_force, "the ground's normal force on the skids, summed", "N",
         f"the weight m g is {params.m * params.g:.0f} N"),
        ("ground_effect", mission.ground_effect, "ground effect: thrust over free air's at equal power", "ratio", "1 in free air"),
    ):
        _log_series(rec, times, f"signals/ground/{name}", values, (name.replace("_", " "),), width=FLIGHT_WIDTH)
        layout.add("ground", f"signals/ground/{name}", title, unit, key=key)
    if mission.phase is not None:
        _log_series(rec, times, "signals/ground/phase", [PHASE_NAMES.index(phase) for phase in mission.phase], ("phase",),
                    width=FLIGHT_WIDTH)
        layout.add("ground", "signals/ground/phase", "phase", "index", key=", ".join(f"{i} {name}" for i, name in enumerate(PHASE_NAMES)))


def _ground_lines(flight: Trajectory, params: Params) -> list[str]:
    """The description's line on the ground's entities (a take-off's and a landing's figures come in the
    command's summary, `mjheli.flights.touchdown.summary_lines`)."""
    ground = ground_of(flight)
    if ground is None:
        return []
    lines = [f"- ground: {ground:g} m below z = 0 (grey-green plane); skid contact forces purple arrows, {contact_scale(params):.3g} "
             f"m/N (a contact's share of the weight draws {CONTACT_ARROW:g} m); ground tab: height, load, ground effect, phase"]
    return lines


def _log_inputs(rec: dict, layout: Layout, times: list, flight: Trajectory, params: Params) -> None:
    """Per input: what the plant got, the limits as lines, and the commanded value both raw (logged,
    not shown) and clipped for display to the limits widened by COMMANDED_MARGIN ranges each way,
    so that a spike does not squash the rest to a line."""
    ends = [rr.TimeColumn(TIMELINE, duration=[flight.time[0], flight.time[-1]])]
    commanded, applied = np.asarray(flight.commanded, dtype=float), np.asarray(flight.applied, dtype=float)
    for i, (name, unit) in enumerate(zip(INPUT_NAMES, input_units(params))):
        lower, upper = params.input_limits[i]
        margin = COMMANDED_MARGIN * (upper - lower)
        root = f"signals/inputs/{name}"
        _log_series(rec, times, f"{root}/applied", applied[:, i], (name,), "applied", color=APPLIED_COLOR, width=FLIGHT_WIDTH)
        _log_series(rec, times, f"{root}/commanded", commanded[:, i], (name,), "commanded", color=COMMANDED_COLOR)
        _log_series(rec, times, f"{root}/commanded_shown", np.clip(commanded[:, i], lower - margin, upper + margin), (name,),
                    f"commanded, shown within limits +- {COMMANDED_MARGIN:g} range", color=COMMANDED_COLOR, width=REPLAY_WIDTH)
        for bound, value in (("lower", lower), ("upper", upper)):
            _log_series(rec, ends, f"{root}/{bound}", [value, value], (name,), f"{bound} limit", color=LIMIT_COLOR, width=REPLAY_WIDTH)
        layout.add("inputs", root, name, unit, hidden=(f"{root}/commanded",),
                   key=f"applied blue, commanded orange (shown within the limits +- {COMMANDED_MARGIN:g} x their range), limits grey")


def _log_by_quantity(rec: dict, layout: Layout, times: list, kind: str, values, names: tuple[str, ...]) -> None:
    """Columns of `values` named by state names, one entity and panel of the controller tab per
    quantity of `QUANTITIES`: signals/<kind>/<quantity>."""
    if not names:  # a controller of one's own has no estimate to show
        return
    values = np.asarray(values, dtype=float).reshape(-1, len(names))
    indices = {name: i for i, name in enumerate(STATE_NAMES)}
    unknown = [name for name in names if name not in indices]
    if unknown:
        raise ValueError(f"{kind} names {unknown} are not state names: the recording cannot tell their units")
    for group, (title, state_indices, unit) in QUANTITIES.items():
        chosen = [j for j, name in enumerate(names) if indices[name] in range(N_STATES)[state_indices]]
        if chosen:
            chosen_names = tuple(names[j] for j in chosen)
            _log_series(rec, times, f"signals/{kind}/{group}", values[:, chosen], chosen_names, kind)
            layout.add("controller", f"signals/{kind}/{group}", f"{kind}: {title}", unit, key=series_key(chosen_names))


def _log_mission(rec: dict, layout: Layout, times: list, flight: Trajectory) -> list[np.ndarray]:
    """A flight in real conditions: the air's motion (where it moves), each sensor against the truth
    it measures (where the sensors are not ideal), and the path: waypoints, the reference point and
    the asked velocity, with the hold's error circle; the wind as an arrow at the helicopter. Returns
    the points drawn in 3D (MuJoCo world) for the camera."""
    mission, state = flight.mission, np.asarray(flight.state, dtype=float)
    origins = np.array([flip_yz(*row) for row in state[:, POSITION]])
    for quantity, columns, unit in (("wind", slice(0, 3), "m/s"), ("wind_rotation", slice(3, 6), "rad/s")):
        if np.any(mission.air[:, columns]):
            _log_series(rec, times, f"signals/conditions/{quantity}", mission.air[:, columns], WIND_NAMES[columns])
            layout.add("conditions", f"signals/conditions/{quantity}", quantity.replace("_", " "), unit,
                       key=series_key(WIND_NAMES[columns]))
    if np.any(mission.air[:, :3]):
        arrows = np.array([flip_yz(*row) for row in mission.air[:, :3]]) * _WIND_SCALE
        rr.log("world/wind", rr.Arrows3D.from_fields(labels=["wind"], show_labels=True, colors=[HUES[1]], radii=[0.03]),
               static=True, **rec)
        rr.send_columns("world/wind", indexes=times, columns=rr.Arrows3D.columns(origins=origins, vectors=arrows), **rec)
    true_ned = np.array([rotate(body_to_earth(*row[EULER]), *row[VELOCITY]) for row in state])
    if mission.navigation is not None:  # sensors that are not ideal
        ned = ("north", "east", "down")
        pairs = {  # name: (measured, truth or None, series names, unit)
            "gyro": (mission.gyro, state[:, RATES], ("p", "q", "r"), "rad/s"),
            "accel": (mission.accel, None, ("x", "y", "z"), "m/s^2"),
            "compass": (mission.heading[:, None], state[:, [PSI]], ("psi",), "rad"),
            "gps_position": (mission.gps_position, state[:, POSITION], ned, "m"),
            "gps_velocity": (mission.gps_velocity, true_ned, ned, "m/s"),
        }
        for name, (measured, truth, names, unit) in pairs.items():
            _log_series(rec, times, f"signals/sensors/{name}/measured", measured, names, "measured")
            if truth is not None:
                _log_series(rec, times, f"signals/sensors/{name}/true", truth, names, "true", tinted=True, width=REPLAY_WIDTH)
            layout.add("conditions", f"signals/sensors/{name}", name.replace("_", " "), unit,
                       key=series_key(names, "" if truth is None else "measured, true lighter"))
        _log_navigation(rec, layout, times, mission, state, true_ned)
    for channel in dict.fromkeys(fault.channel for fault in mission.faults):
        acting = [any(fault.active(t) for fault in mission.faults if fault.channel == channel) for t in flight.time]
        _log_series(rec, times, f"signals/faults/{channel}", np.array(acting, dtype=float)[:, None], (channel,), "fault acting")
        layout.add("conditions", f"signals/faults/{channel}", f"fault on {channel}", "1", key=series_key((channel,)))
    if mission.waypoints is None:
        return []
    _log_series(rec, times, "signals/guidance/asked_velocity", mission.asked_velocity, ("north", "east", "down"))
    layout.add("controller", "signals/guidance/asked_velocity", "guidance: asked velocity", "m/s",
               key=series_key(("north", "east", "down")))
    points = np.array([flip_yz(*row) for row in mission.waypoints])
    hold = bool(np.all(mission.waypoints == mission.waypoints[0]))
    labels = ["hold point"] if hold else [f"waypoint {i}" for i in range(len(points))]
    rr.log("world/path/waypoints", rr.LineStrips3D([points], colors=[LIMIT_COLOR], radii=[0.01]),
           rr.Points3D(points[: len(labels)], colors=[LIMIT_COLOR], radii=[0.05], labels=labels, show_labels=True), static=True, **rec)
    targets = np.array([flip_yz(*row) for row in mission.target])
    rr.log("world/path/target", rr.Points3D.from_fields(labels=["target"], show_labels=True, colors=[HUES[2]], radii=[0.06]),
           static=True, **rec)
    rr.send_columns("world/path/target", indexes=times, columns=rr.Points3D.columns(positions=targets), **rec)
    if hold:
        radius = hold_error_p95(state, mission.waypoints[0])
        distance = path_error(state[:, POSITION], mission.waypoints[:1])
        _log_series(rec, times, "signals/guidance/hold/distance", distance, ("distance",))
        ends = [rr.TimeColumn(TIMELINE, duration=[flight.time[0], flight.time[-1]])]
        _log_series(rec, ends, "signals/guidance/hold/p95", [radius, radius], ("95th percentile",), color=LIMIT_COLOR)
        layout.add("controller", "signals/guidance/hold", "hold: horizontal distance of the true position from the point", "m",
                   key=f"distance red, its 95th percentile ({radius:.2f} m) grey")
        _log_hold_from_above(rec, state, mission.waypoints[0], radius, float(distance.max()))
        layout.hold = True
        circle = np.linspace(0.0, 2.0 * math.pi, 65)
        ring = points[0] + np.c_[radius * np.cos(circle), radius * np.sin(circle), np.zeros_like(circle)]
        rr.log("world/path/hold_error", rr.LineStrips3D([ring], colors=[HUES[0]], radii=[0.01], labels=[f"p95 = {radius:.2f} m"],
                                                        show_labels=True), static=True, **rec)
        return [points, ring]
    return [points]


def _log_hold_from_above(rec: dict, state: np.ndarray, point: np.ndarray, p95: float, largest: float) -> None:
    """A hold seen from above, in metres from the point (2D view: x east, y south, so north is up):
    the true path, and circles at its 95th percentile and largest distance, labelled, for the scale."""
    offset = state[:, POSITION][:, :2] - np.asarray(point)[:2]
    rr.log("hold/path", rr.LineStrips2D([np.c_[offset[:, 1], -offset[:, 0]]], colors=[_FLIGHT_COLOR], radii=[0.003]), static=True,
           **rec)
    turn = np.linspace(0.0, 2.0 * math.pi, 97)
    for name, radius, color, at in (("p95", p95, HUES[0], -0.25 * math.pi), ("largest", largest, LIMIT_COLOR, 0.25 * math.pi)):
        label = f"{'95th percentile' if name == 'p95' else 'largest'} {radius:.2f} m"
        rr.log(f"hold/{name}", rr.LineStrips2D([np.c_[radius * np.cos(turn), radius * np.sin(turn)]], colors=[color], radii=[0.004]),
               rr.Points2D([[radius * math.cos(at), radius * math.sin(at)]], colors=[color], radii=[0.008], labels=[label],
                           show_labels=True), static=True, **rec)  # the label on the circle, not at its centre
    rr.log("hold/point", rr.Points2D([[0.0, 0.0]], colors=[LIMIT_COLOR], radii=[0.01], labels=["hold point"], show_labels=True),
           static=True, **rec)


def hold_error_p95(state: np.ndarray, point: np.ndarray) -> float:
    """95th percentile [m] over the flight of the true position's horizontal distance to the hold point (NED)."""
    return float(np.percentile(path_error(np.asarray(state)[:, POSITION], np.asarray(point)[None, :]), 95))


def _log_navigation(rec: dict, layout: Layout, times: list, mission, state: np.ndarray, true_ned: np.ndarray) -> None:
    """The navigation filter's estimates against the truth: position, velocity, attitude, the sensors' biases and drifts."""
    nominal, errors = mission.navigation, mission.sensor_errors
    euler = np.array([quaternion_to_euler(*row[6:10]) for row in nominal])
    axes, ned = ("x", "y", "z"), ("north", "east", "down")
    pairs = {  # name: (estimated, truth, series names, unit)
        "position": (nominal[:, 0:3], state[:, POSITION], ned, "m"),
        "velocity": (nominal[:, 3:6], true_ned, ned, "m/s"),
        "attitude": (euler, state[:, EULER], ("phi", "theta", "psi"), "rad"),
        "gyro_bias": (nominal[:, 10:13], errors[:, 0:3], axes, "rad/s"),
        "accel_bias": (nominal[:, 13:16], errors[:, 3:6], axes, "m/s^2"),
        "gps_drift": (nominal[:, 16:19], errors[:, 6:9], ned, "m"),
        "compass_drift": (nominal[:, 19:20], errors[:, 9:10], ("psi",), "rad"),
    }
    for name, (estimated, truth, names, unit) in pairs.items():
        _log_series(rec, times, f"signals/navigation/{name}/estimated", estimated, names, "estimated")
        _log_series(rec, times, f"signals/navigation/{name}/true", truth, names, "true", tinted=True, width=REPLAY_WIDTH)
        layout.add("navigation", f"signals/navigation/{name}", "navigation: " + name.replace("_", " "), unit,
                   key=series_key(names, "estimated, true lighter"))


def _log_series(
    rec: dict, times: list, entity: str, values, names, label: str | None = None, *, color=None, tinted: bool = False,
    width: float = SERIES_WIDTH,
) -> None:
    """Columns of `values` (N, len(names)) as named series of one entity, styled once (static): in
    `color`, else series i in HUES[i] (lightened when `tinted`)."""
    values = np.asarray(values, dtype=float).reshape(-1, len(names))
    colors = [color or (tint(hue) if tinted else hue) for hue in HUES[: len(names)]] if len(names) <= len(HUES) else None
    style = rr.SeriesLines(names=[name if label is None else f"{name} ({label})" for name in names], colors=colors,
                           widths=[width] * len(names))
    rr.log(entity, style, static=True, **rec)
    rr.send_columns(entity, indexes=times, columns=rr.Scalars.columns(scalars=values), **rec)


def _pair(flight: str, replays: list[str]) -> str:
    """How a panel's title tells the flight from its replays."""
    return f"{flight} line, {', '.join(replays)} dots" if replays else ""


def _log_model_series(rec: dict, time: np.ndarray, entity: str, values, names, model: str, *, replayed: bool) -> tuple[str, ...]:
    """One plant's series at the sample times `time` [s], as a line; a replay's is shown instead as
    dots of the same hue, lighter, at every DOT_EVERY-th sample (`entity`_dots), so that both show
    where they agree. Returns the entities to leave out of the panel (the replay's line)."""
    _log_series(rec, [rr.TimeColumn(TIMELINE, duration=time)], entity, values, names, model, width=FLIGHT_WIDTH)
    if not replayed:
        return ()
    values = np.asarray(values, dtype=float).reshape(-1, len(names))[::DOT_EVERY]
    sampled = [rr.TimeColumn(TIMELINE, duration=np.asarray(time)[::DOT_EVERY])]
    colors = [tint(hue) for hue in HUES[: len(names)]] if len(names) <= len(HUES) else None
    rr.log(f"{entity}_dots", rr.SeriesPoints(names=[f"{name} ({model})" for name in names], colors=colors,
                                             markers=["circle"] * len(names), marker_sizes=[DOT_SIZE] * len(names)),
           static=True, **rec)
    rr.send_columns(f"{entity}_dots", indexes=sampled, columns=rr.Scalars.columns(scalars=values), **rec)
    return (entity,)


def _log_pose(
    rec: dict, layout: Layout, time: np.ndarray, model: str, state: np.ndarray, applied: np.ndarray, params: Params, *, replayed: bool,
    pair: str,
) -> None:
    """One plant's helicopter in MuJoCo's world: pose, path, airframe, tilted rotor disc, force
    arrows, and the rotor signals of `ROTOR_GROUPS` (the rotor evaluated on each sample's state
    and applied inputs). A replay is drawn as a ghost."""
    root, color = f"world/{model}", _REPLAY_COLOR if replayed else _FLIGHT_COLOR
    times = [rr.TimeColumn(TIMELINE, duration=time)]
    thrust_scale, tail_scale = arrow_scales(params)
    position = np.array([flip_yz(*row) for row in state[:, POSITION]])
    wxyz = np.array([quaternion_ned_to_mujoco(*euler_to_quaternion(*row)) for row in state[:, EULER]])
    pose = rr.Transform3D.columns(translation=position, quaternion=wxyz[:, [1, 2, 3, 0]])
    rr.send_columns(root, indexes=times, columns=pose, **rec)
    _log_path(rec, model, position, color, replayed=replayed)

    rotor = [
        evaluate_rotor(params, u=s[U], v=s[V], w=s[W], p=s[P], q=s[Q], r=s[R], beta_CR1s=s[BETA_CR1S], beta_CR1c=s[BETA_CR1C],
                       beta_1s=s[BETA_1S], beta_1c=s[BETA_1C], r_fb=s[R_FB],
                       u_lat=a[U_LAT], u_long=a[U_LONG], u_col=a[U_COL], u_ped=a[U_PED])
        for s, a in zip(state.tolist(), applied.tolist())
    ]
    signals = {
        "thrust": [[o.main_rotor.T] for o in rotor],
        "flapping": [[o.main_rotor.beta_1s, o.main_rotor.beta_1c] for o in rotor],
        "tail_rotor": [[o.T_TR] for o in rotor],
    }
    for group, (title, names, unit) in ROTOR_GROUPS.items():
        hidden = _log_model_series(rec, time, f"signals/{group}/{model}", signals[group], names, model, replayed=replayed)
        layout.add("rotor", f"signals/{group}", title, unit, key=series_key(names, pair), hidden=hidden)

    # Forces in FLU: the main rotor's is the wrench's force less the tail rotor's, which acts along y_b.
    main_force = np.array([flip_yz(o.force[0], o.force[1] - o.T_TR, o.force[2]) for o in rotor])
    tail_force = np.array([flip_yz(0.0, o.T_TR, 0.0) for o in rotor])
    hub = np.tile(flip_yz(params.l_m, params.y_m, -params.h_m), (len(rotor), 1))
    tail_hub = np.tile(flip_yz(-params.l_t, 0.0, -params.h_t), (len(rotor), 1))
    length = np.linalg.norm(main_force, axis=1, keepdims=True)
    # no thrust (flat pitch on the ground, docs/model.md 18.2): the disc drawn level
    tilt = _tilt_from_z(np.where(length > 0.0, main_force / np.where(length > 0.0, length, 1.0), (0.0, 0.0, 1.0)))
    for entity, columns in [
        ("main_rotor", rr.Transform3D.columns(translation=hub, quaternion=tilt)),
        ("thrust", rr.Arrows3D.columns(origins=hub, vectors=main_force * thrust_scale)),
        ("tail_rotor", rr.Arrows3D.columns(origins=tail_hub, vectors=tail_force * tail_scale)),
    ]:
        rr.send_columns(f"{root}/{entity}", indexes=times, columns=columns, **rec)
    _log_airframe(rec, root, color, params, tail_hub[0], f"{model} (replay)" if replayed else model, replayed=replayed)


def _log_path(rec: dict, model: str, position: np.ndarray, color, *, replayed: bool) -> None:
    """The flown path, thin: the flight's in _PATH_PIECES pieces shaded from light (start) to its
    colour (end), so that the time can be read off it; a replay's in its ghost colour."""
    if replayed:
        pieces, colors = [position], [color]
    else:
        bounds = np.unique(np.linspace(0, len(position) - 1, _PATH_PIECES + 1).round().astype(int))
        pieces = [position[a: b + 1] for a, b in itertools.pairwise(bounds)] or [position]
        shade = np.linspace(0.75, 0.0, len(pieces))[:, None]
        colors = np.round(np.array(color[:3]) + (255 - np.array(color[:3])) * shade).astype(np.uint8)
    rr.log(f"world/path/{model}", rr.LineStrips3D(pieces, colors=colors, radii=[0.008]), static=True, **rec)


def _log_airframe(rec: dict, root: str, color, params: Params, tail_hub, label: str, *, replayed: bool) -> None:
    """Static geometry in the body frame FLU: fuselage (labelled with the plant; a replay's a
    wireframe a little larger, so that it shows around the flight's solid one where they coincide),
    tail boom, rotor disc (in its own frame), arrow styles."""
    circle = np.linspace(0.0, 2.0 * math.pi, 65)
    disc = np.c_[params.R * np.cos(circle), params.R * np.sin(circle), np.zeros_like(circle)]
    scale = _GHOST_SCALE if replayed else 1.0
    body = rr.Boxes3D(half_sizes=[np.array([0.7, 0.2, 0.3]) * scale], centers=[[0.1, 0.0, -0.15]], colors=[color],
                      fill_mode="majorwireframe" if replayed else "solid")
    # the label above the nose for the flight, above the tail for a replay, so that the two never cover each other
    name = rr.Points3D([[tail_hub[0] if replayed else 0.8, 0.0, 0.6]], colors=[color], radii=[0.01], labels=[label], show_labels=True)
    for entity, archetype in [
        ("body", body),
        ("label", name),
        ("boom", rr.LineStrips3D([[[0.0, 0.0, 0.0], tail_hub]], colors=[color], radii=[0.04 * scale])),
        ("main_rotor", rr.LineStrips3D([disc * scale], colors=[color], radii=[0.015])),
        ("thrust", rr.Arrows3D.from_fields(colors=[color], radii=[0.02])),
        ("tail_rotor", rr.Arrows3D.from_fields(colors=[color], radii=[0.02])),
    ]:
        rr.log(f"{root}/{entity}", archetype, static=True, **rec)


def _tilt_from_z(normal: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of the shortest rotations taking +z to the unit vectors `normal`."""
    x, y, z = normal.T
    q = np.c_[-y, x, np.zeros_like(z), 1.0 + z]  # (z cross n, 1 + z . n), then normalised
    q[np.linalg.norm(q, axis=1) < 1e-9] = (1.0, 0.0, 0.0, 0.0)  # n = -z: half a turn about x
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _stop_note(model: str, time: np.ndarray, rows: int) -> str:
    """What `events` and the description say about a replay kept for its first `rows` samples."""
    return f"the {model} replay stopped following the flight at t = {time[rows]:g} s; recorded up to t = {time[rows - 1]:g} s"


def _markdown(flight: Trajectory, replays: list[str], stopped: dict[str, int], description: str, params: Params) -> str:
    """The run's description: the command's summary first, as a list (`_summary_list`), then what
    was flown, the frames and the signal conventions."""
    scenario = "custom start" if flight.scenario is None else f"Table 11.5 case {flight.scenario}"
    shown = (
        f"replayed open loop with the same applied inputs on: {', '.join(replays)} (3D: blue wireframe; plots: lighter dots, "
        f"one per {DOT_EVERY} samples; the differences at every sample)"
        if replays else "no replay"
    )
    thrust_scale, tail_scale = arrow_scales(params)
    return "\n".join(
        [
            "# mjheli flight",
            "",
            *_summary_list(description),
            *(f"- {_stop_note(model, flight.time, rows)} (see `events`)" for model, rows in stopped.items()),
            "",
            "## what is drawn",
            "",
            f"- plant: **{flight.plant}** (3D: orange, solid; plots: lines), "
            + f"controller design: **{flight.design}**, {scenario}",
            f"- helicopter: {params.label}",
            f"- {len(flight.time)} samples, {flight.time[0]:g} to {flight.time[-1]:g} s; {shown}",
            f"- 3D: MuJoCo's z-up world (x, -y, -z of NED), body FLU; arrows {thrust_scale:.3g} m/N (thrust), "
            + f"{tail_scale:.3g} m/N (tail rotor)",
            "- signals: SI units, NED position, body FRD velocity and rates, Euler angles in rad; "
            + f"differences = {flight.plant} - replay",
            f"- inputs: commanded shown clipped to the limits +- {COMMANDED_MARGIN:g} x their range; "
            + "the raw value is `signals/inputs/<input>/commanded`",
            *_ground_lines(flight, params),
        ]
    )


def _summary_list(description: str) -> list[str]:
    """The command's summary as markdown: its first line bold, each further line ("  key: value")
    an item of a list, as printed."""
    first, *rest = [line.strip() for line in description.splitlines() if line.strip()] or [""]
    return [f"**{first}**", "", *(f"- {line}" for line in rest)] if first else []
