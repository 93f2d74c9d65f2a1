"""rerun recording of a flight: both models' poses in 3D, their signals, the inputs and a blueprint.

World frame: MuJoCo's z-up world (x, -y, -z of the NED earth frame) with the body frame FLU, so
the viewer's up is up (MODEL.md section 1). Entities:

    description                              markdown summary of the run (static)
    world                                    RIGHT_HAND_Z_UP (static)
    world/{heli,reference}                   pose of the MuJoCo plant / the reference model
    world/{heli,reference}/body, /boom       airframe (static, FLU)
    world/{heli,reference}/main_rotor        disc of radius R at the hub, tilted with the TPP
    world/{heli,reference}/thrust            main-rotor force from the hub [THRUST_SCALE m/N]
    world/{heli,reference}/tail_rotor        tail-rotor force at x_b = -l_t [TAIL_SCALE m/N]
    world/path/{mujoco,reference}            flown path (static)
    signals/<group>/{mujoco,reference}       state groups of `GROUPS`, rotor groups of `ROTOR_GROUPS`
    signals/difference/<group>               mujoco - reference, per state group
    signals/inputs/{commanded,applied}       u_lat u_long u_col u_ped
    signals/inputs/{lower,upper}             saturation limits (Table 9.1)
    signals/estimate, signals/measurement    the controller's estimate and measured outputs

Signals keep the state's units and frames (SI, NED, rad). Time series go out as whole columns on
the `sim_time` timeline (seconds); styles are static.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .frames import euler_to_quaternion, flip_yz, quaternion_ned_to_mujoco
from .params import R50, Params
from .rotor import evaluate_rotor
from .state import (
    INPUT_LIMITS,
    BETA_CR1C,
    BETA_CR1S,
    CONTROL_ROTOR,
    EULER,
    INPUT_NAMES,
    POSITION,
    RATES,
    STATE_NAMES,
    U_COL,
    U_LAT,
    U_LONG,
    U_PED,
    VELOCITY,
    P,
    Q,
    U,
    V,
    W,
)
from .trajectory import MEASUREMENT_NAMES, Trajectory

APPLICATION_ID = "mjheli"
TIMELINE = "sim_time"
GROUPS = {"position": POSITION, "velocity": VELOCITY, "attitude": EULER, "rates": RATES, "control_rotor": CONTROL_ROTOR}
ROTOR_GROUPS = {"thrust": ("T",), "flapping": ("beta_1s", "beta_1c"), "tail_rotor": ("T_TR",)}
THRUST_SCALE = 1.0 / 435.0  # m/N: the hover thrust draws 1 m
TAIL_SCALE = 0.05  # m/N: the 52 N pedal limit draws 2.6 m

_POSES = {"mujoco": "world/heli", "reference": "world/reference"}
_BODY_COLOR = {"mujoco": (230, 120, 40, 255), "reference": (120, 170, 255, 90)}  # reference: a ghost
_SERIES_COLORS = ((228, 26, 28), (55, 126, 184), (77, 175, 74), (152, 78, 163))
_WIDTH = {"mujoco": 2.0, "reference": 1.0}
_LIMIT_COLOR = (128, 128, 128)


def new_stream(
    *, save: str | Path | None = None, spawn: bool = False, connect: str | None = None, recording_id: str | None = None
) -> rr.RecordingStream:
    """A RecordingStream writing to any of: the file `save`, a spawned viewer, the viewer at
    `connect` ("" for the default address). With none of them it buffers in memory."""
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    sinks = []
    if save is not None:
        sinks.append(rr.FileSink(str(save)))
    if spawn:
        rr.spawn(connect=False, recording=stream)
        sinks.append(rr.GrpcSink())  # the spawned viewer listens on rerun's default address
    if connect is not None and not (spawn and connect == ""):  # "" is that same default address
        sinks.append(rr.GrpcSink(connect or None))
    if sinks:
        stream.set_sinks(*sinks)
    return stream


def record(
    mujoco: Trajectory,
    reference_states: np.ndarray | None,
    path: str | Path | None = None,
    *,
    spawn: bool = False,
    connect: str | None = None,
    description: str = "",
    params: Params = R50,
) -> Path | None:
    """Log a flight to the sinks of `new_stream` and close them; returns the file written, if any."""
    stream = new_stream(save=path, spawn=spawn, connect=connect)
    try:
        log_flight(stream, mujoco, reference_states, description=description, params=params)
    finally:
        stream.flush()
        stream.disconnect()  # closes the sinks: the file gets its footer
    return None if path is None else Path(path)


def save_recording(
    mujoco: Trajectory,
    reference_states: np.ndarray | None,
    path: str | Path,
    *,
    description: str = "",
    params: Params = R50,
) -> Path:
    """Write a flight to the .rrd file `path` and return it."""
    return record(mujoco, reference_states, path, description=description, params=params)


def log_flight(
    stream: rr.RecordingStream | None,
    mujoco: Trajectory,
    reference_states: np.ndarray | None = None,
    *,
    description: str = "",
    limits: np.ndarray = INPUT_LIMITS,
    params: Params = R50,
) -> None:
    """Log one flight and the blueprint to `stream` (None: rerun's current recording).

    `reference_states` (N, 16) is the reference model flown with `mujoco.applied`, sampled at
    `mujoco.time`; None leaves out the reference and the differences. `limits` (4, 2): lower and
    upper bound of each input (default: the controller's saturation, Table 9.1).
    """
    rec = {"recording": stream}
    states = {"mujoco": np.asarray(mujoco.state, dtype=float)}
    if reference_states is not None:
        states["reference"] = np.asarray(reference_states, dtype=float)
        if states["reference"].shape != states["mujoco"].shape:
            raise ValueError(
                f"reference_states must have shape {states['mujoco'].shape}, got {states['reference'].shape}"
            )
    times = [rr.TimeColumn(TIMELINE, duration=np.asarray(mujoco.time, dtype=float))]
    applied = np.asarray(mujoco.applied, dtype=float)

    rr.send_blueprint(blueprint(), **rec)
    rr.log(
        "description",
        rr.TextDocument(_markdown(mujoco, reference_states is not None, description), media_type=rr.MediaType.MARKDOWN),
        static=True,
        **rec,
    )
    rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, **rec)

    for model, state in states.items():
        _log_pose(rec, times, model, state, applied, params)
        for group, indices in GROUPS.items():
            _log_series(rec, times, f"signals/{group}/{model}", state[:, indices], STATE_NAMES[indices], model)
    if "reference" in states:
        difference = states["mujoco"] - states["reference"]
        for group, indices in GROUPS.items():
            _log_series(rec, times, f"signals/difference/{group}", difference[:, indices], STATE_NAMES[indices])

    for kind in ("commanded", "applied"):
        _log_series(rec, times, f"signals/inputs/{kind}", getattr(mujoco, kind), INPUT_NAMES, kind)
    ends = [rr.TimeColumn(TIMELINE, duration=[mujoco.time[0], mujoco.time[-1]])]
    for bound, values in zip(("lower", "upper"), np.asarray(limits, dtype=float).T):
        _log_series(
            rec, ends, f"signals/inputs/{bound}", np.tile(values, (2, 1)), INPUT_NAMES, bound, color=_LIMIT_COLOR
        )
    _log_series(rec, times, "signals/estimate", mujoco.estimate, tuple(mujoco.estimate_names))
    _log_series(rec, times, "signals/measurement", mujoco.measurement, MEASUREMENT_NAMES)


def blueprint() -> rrb.Blueprint:
    """The 3D view and the description beside tabs of time series: states (both models in each
    panel), inputs (one panel per input, with its limits), rotor, differences, controller."""

    def panel(group: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=f"signals/{group}", name=group)

    inputs = [
        rrb.TimeSeriesView(
            origin="signals/inputs",
            name=name,
            overrides={
                f"signals/inputs/{kind}": rr.SeriesLines.from_fields(
                    visible_series=[j == i for j in range(len(INPUT_NAMES))]
                ).visualizer()
                for kind in ("commanded", "applied", "lower", "upper")
            },
        )
        for i, name in enumerate(INPUT_NAMES)
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="3D"),
                rrb.TextDocumentView(origin="description"),
                row_shares=[3, 1],
            ),
            rrb.Tabs(
                rrb.Grid(*map(panel, GROUPS), name="states"),
                rrb.Grid(*inputs, name="inputs"),
                rrb.Grid(*map(panel, ROTOR_GROUPS), name="rotor"),
                rrb.Grid(*(panel(f"difference/{group}") for group in GROUPS), name="mujoco - reference"),
                rrb.Grid(panel("estimate"), panel("measurement"), name="controller"),
            ),
            column_shares=[2, 3],
        ),
        collapse_panels=True,
    )


def _log_series(rec: dict, times: list, entity: str, values, names, label: str | None = None, *, color=None) -> None:
    """Columns of `values` (N, len(names)) as named series of one entity, styled once (static)."""
    if not names:
        return
    values = np.asarray(values, dtype=float).reshape(-1, len(names))
    width = _WIDTH.get(label, 1.5)
    style = rr.SeriesLines(
        names=[name if label is None else f"{name} ({label})" for name in names],
        colors=[color or c for c in _SERIES_COLORS[: len(names)]] if len(names) <= len(_SERIES_COLORS) else None,
        widths=[width] * len(names),
    )
    rr.log(entity, style, static=True, **rec)
    rr.send_columns(entity, indexes=times, columns=rr.Scalars.columns(scalars=values), **rec)


def _log_pose(rec: dict, times: list, model: str, state: np.ndarray, applied: np.ndarray, params: Params) -> None:
    """One model in MuJoCo's world: pose, path, airframe, tilted rotor disc, force arrows, and the
    rotor signals of `ROTOR_GROUPS` (the rotor evaluated on each sample's state and applied inputs)."""
    root, color = _POSES[model], _BODY_COLOR[model]
    position = np.array([flip_yz(*row) for row in state[:, POSITION]])
    wxyz = np.array([quaternion_ned_to_mujoco(*euler_to_quaternion(*row)) for row in state[:, EULER]])
    pose = rr.Transform3D.columns(translation=position, quaternion=wxyz[:, [1, 2, 3, 0]])
    rr.send_columns(root, indexes=times, columns=pose, **rec)
    rr.log(f"world/path/{model}", rr.LineStrips3D([position], colors=[color], radii=[0.02]), static=True, **rec)

    rotor = [
        evaluate_rotor(params, u=s[U], v=s[V], w=s[W], p=s[P], q=s[Q], beta_CR1s=s[BETA_CR1S], beta_CR1c=s[BETA_CR1C],
                       u_lat=a[U_LAT], u_long=a[U_LONG], u_col=a[U_COL], u_ped=a[U_PED])
        for s, a in zip(state.tolist(), applied.tolist())
    ]  # fmt: skip
    signals = {
        "thrust": [[o.main_rotor.T] for o in rotor],
        "flapping": [[o.main_rotor.beta_1s, o.main_rotor.beta_1c] for o in rotor],
        "tail_rotor": [[o.T_TR] for o in rotor],
    }
    for group, names in ROTOR_GROUPS.items():
        _log_series(rec, times, f"signals/{group}/{model}", signals[group], names, model)

    # Forces in FLU: the main rotor's is the wrench's force less the tail rotor's, which acts along y_b.
    main_force = np.array([flip_yz(o.force[0], o.force[1] - o.T_TR, o.force[2]) for o in rotor])
    tail_force = np.array([flip_yz(0.0, o.T_TR, 0.0) for o in rotor])
    hub = np.tile(flip_yz(params.l_m, params.y_m, -params.h_m), (len(rotor), 1))
    tail_hub = np.tile(flip_yz(-params.l_t, 0.0, -params.h_t), (len(rotor), 1))
    tilt = _tilt_from_z(main_force / np.linalg.norm(main_force, axis=1, keepdims=True))
    for entity, columns in [
        ("main_rotor", rr.Transform3D.columns(translation=hub, quaternion=tilt)),
        ("thrust", rr.Arrows3D.columns(origins=hub, vectors=main_force * THRUST_SCALE)),
        ("tail_rotor", rr.Arrows3D.columns(origins=tail_hub, vectors=tail_force * TAIL_SCALE)),
    ]:
        rr.send_columns(f"{root}/{entity}", indexes=times, columns=columns, **rec)
    _log_airframe(rec, root, color, params, tail_hub[0])


def _log_airframe(rec: dict, root: str, color, params: Params, tail_hub) -> None:
    """Static geometry in the body frame FLU: fuselage, tail boom, rotor disc (in its own frame), arrow styles."""
    circle = np.linspace(0.0, 2.0 * math.pi, 65)
    disc = np.c_[params.R * np.cos(circle), params.R * np.sin(circle), np.zeros_like(circle)]
    for entity, archetype in [
        ("body", rr.Boxes3D(half_sizes=[[0.7, 0.2, 0.3]], centers=[[0.1, 0.0, -0.15]], colors=[color], fill_mode="solid")),
        ("boom", rr.LineStrips3D([[[0.0, 0.0, 0.0], tail_hub]], colors=[color], radii=[0.04])),
        ("main_rotor", rr.LineStrips3D([disc], colors=[color], radii=[0.015])),
        ("thrust", rr.Arrows3D.from_fields(colors=[color], radii=[0.02])),
        ("tail_rotor", rr.Arrows3D.from_fields(colors=[color], radii=[0.02])),
    ]:  # fmt: skip
        rr.log(f"{root}/{entity}", archetype, static=True, **rec)


def _tilt_from_z(normal: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of the shortest rotations taking +z to the unit vectors `normal`."""
    x, y, z = normal.T
    q = np.c_[-y, x, np.zeros_like(z), 1.0 + z]  # (z cross n, 1 + z . n), then normalised
    q[np.linalg.norm(q, axis=1) < 1e-9] = (1.0, 0.0, 0.0, 0.0)  # n = -z: half a turn about x
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _markdown(mujoco: Trajectory, with_reference: bool, description: str) -> str:
    """The run's description: what was flown, the frames and the signal conventions."""
    scenario = "custom start" if mujoco.scenario is None else f"Table 11.5 case {mujoco.scenario}"
    reference = (
        "the reference model flown with the same applied inputs (ghost)" if with_reference else "no reference model"
    )
    return "\n".join(
        [
            "# mjheli flight",
            "",
            f"- plant: **{mujoco.plant}**, controller design: **{mujoco.design}**, {scenario}",
            f"- {len(mujoco.time)} samples, {mujoco.time[0]:g} to {mujoco.time[-1]:g} s; {reference}",
            f"- 3D: MuJoCo's z-up world (x, -y, -z of NED), body FLU; arrows {THRUST_SCALE:.3g} m/N (thrust), "
            + f"{TAIL_SCALE:g} m/N (tail rotor)",
            "- signals: SI units, NED position, body FRD velocity and rates, Euler angles in rad; "
            + "`difference` = mujoco - reference",
            *(["", description] if description else []),
        ]
    )
