"""The hover task that the environments pose, over batches of states: what the agent observes, its
reward, when an episode ends, and how an episode starts.

The single environment (`mjheli.envs.hover`) and the vector one (`mjheli.envs.vector`) both call
these functions, the single one on a batch of one, so that they agree to the last bit.

Observation (float32, `OBSERVATION_NAMES`, each clipped to `OBSERVATION_BOUNDS`):
    dx, dy, dz       position less the target, NED [m], within +-MAX_OFFSET
    u, v, w          body velocity [m/s], within +-MAX_SPEED
    sin, cos of phi, theta, psi   the 3-2-1 Euler angles, continuous across +-pi, within +-1
    p, q, r          body rates [rad/s], within +-MAX_RATE

Reward per 20 ms step (a the action in [-1, 1]^4, a_trim the hover trim's inputs as an action,
d = |position - target| [m], Theta the Euler angles wrapped to (-pi, pi] [rad]):
    c = k_d d + VELOCITY_WEIGHT |v_b|^2 + ATTITUDE_WEIGHT |Theta|^2 + RATE_WEIGHT |omega_b|^2
        + EFFORT_WEIGHT |a - a_trim|^2
    r = HOVER_BONUS [in hover] + exp(-c) - TERMINATION_PENALTY [terminated]
with "in hover" the box of `mjheli.flights.flight.in_hover` (Table 11.5: every |Euler angle| < 0.1 rad,
every |body velocity| < 0.5 m/s; the heading to hold is psi = 0, the trim's) and k_d the
environment's position weight. Every step flown earns between 0 and 2, so flying on always pays
better than ending the episode: with a cost per step instead, an agent far from hover learns that
ending the episode early costs it least.

An episode ends (terminated) when the plant fails (`mjheli.errors.MjheliError`), when the helicopter
is more than MAX_OFFSET from the target, tilts beyond pi/2 (body z axis above the horizon:
cos phi cos theta < 0), or reaches the ground (`Conditions.height` below z = 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from mjheli.campaigns.envelope import Envelope
from mjheli.errors import InputError
from mjheli.flights.flight import in_hover, initial_state
from mjheli.physics.frames import wrapped_angle
from mjheli.physics.params import Params
from mjheli.physics.state import EULER, PHI, POSITION, RATES, THETA, VELOCITY, Z, checked_vector

OBSERVATION_NAMES = ("dx", "dy", "dz", "u", "v", "w", "sin_phi", "cos_phi", "sin_theta", "cos_theta", "sin_psi", "cos_psi",
                     "p", "q", "r")
MAX_OFFSET = 50.0  # m from the target: beyond it the episode ends, so the clipped offset never saturates before
MAX_SPEED = 100.0  # m/s, the largest start offset a flight takes (mjheli.flights.flight.OFFSET_LIMITS)
MAX_RATE = 4.0 * math.pi  # rad/s, two turns a second: twice the largest start rate
OBSERVATION_BOUNDS = np.array([MAX_OFFSET] * 3 + [MAX_SPEED] * 3 + [1.0] * 6 + [MAX_RATE] * 3, dtype=np.float32)

HOVER_BONUS = 1.0  # per step in the hover box
VELOCITY_WEIGHT = 0.01  # per (m/s)^2: at 10 m/s a step earns e^-1 of its best
ATTITUDE_WEIGHT = 0.5  # per rad^2
RATE_WEIGHT = 0.1  # per (rad/s)^2
EFFORT_WEIGHT = 0.01  # per unit of action squared
TERMINATION_PENALTY = 100.0  # once, on a failure or leaving the bounds: the most that 50 steps (1 s) can earn
HOVER_POSITION_WEIGHT = 0.01  # per m from the target, Hover-v0: holding a place matters less than holding hover
WAYPOINT_POSITION_WEIGHT = 0.1  # per m, Waypoints-v0: reaching the target is the task
WAYPOINT_BOX = (20.0, 20.0, 5.0)  # m, Waypoints-v0 draws its target within +- these of the origin (north, east, down)
NO_TARGET_BOX = (0.0, 0.0, 0.0)  # Hover-v0: the target is the trim's position, the origin


def to_inputs(actions: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Actions (..., 4) in [-1, 1] as inputs, affinely onto each input's [lower, upper] (Table 9.1)."""
    lower, upper = limits[:, 0], limits[:, 1]
    inputs = lower + (np.asarray(actions, dtype=float) + 1.0) * 0.5 * (upper - lower)
    return np.clip(inputs, lower, upper)  # only the rounding of the ends: the actions are checked to lie in [-1, 1]


def to_actions(inputs: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """The inverse of `to_inputs`."""
    lower, upper = limits[:, 0], limits[:, 1]
    return 2.0 * (np.asarray(inputs, dtype=float) - lower) / (upper - lower) - 1.0


def checked_actions(actions, shape: tuple[int, ...]) -> np.ndarray:
    """Actions of `shape`, finite and within [-1, 1], as float64; InputError otherwise."""
    try:
        array = np.asarray(actions, dtype=float)
    except (TypeError, ValueError) as error:
        raise InputError(f"an action must be numbers of shape {shape}, got {actions!r} ({error})") from None
    if array.shape != shape:
        raise InputError(f"an action must have shape {shape} (u_lat, u_long, u_col, u_ped in [-1, 1]), got shape {array.shape}")
    if not np.isfinite(array).all() or np.abs(array).max(initial=0.0) > 1.0:
        raise InputError(f"actions must lie in [-1, 1] (the action space; clip a policy's output to it), got {array.tolist()}")
    return array


def observe(states: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The observations (N, len(OBSERVATION_NAMES)) of states (N, N_STATES) with targets (N, 3)."""
    angles = states[:, EULER]
    trig = np.stack([np.sin(angles), np.cos(angles)], axis=2).reshape(len(states), 6)  # sin phi, cos phi, sin theta, ...
    raw = np.concatenate([states[:, POSITION] - targets, states[:, VELOCITY], trig, states[:, RATES]], axis=1)
    return np.clip(raw, -OBSERVATION_BOUNDS, OBSERVATION_BOUNDS).astype(np.float32)


def distances(states: np.ndarray, targets: np.ndarray) -> np.ndarray:
    return np.sqrt(((states[:, POSITION] - targets) ** 2).sum(axis=1))


def rewards(states, targets, actions, trim_action, position_weight: float, terminated) -> np.ndarray:
    """The module docstring's reward (N,) of the steps that ended in `states` under `actions` (N, 4)."""
    cost = (position_weight * distances(states, targets) + VELOCITY_WEIGHT * (states[:, VELOCITY] ** 2).sum(axis=1)
            + ATTITUDE_WEIGHT * (wrapped_angle(states[:, EULER]) ** 2).sum(axis=1) + RATE_WEIGHT * (states[:, RATES] ** 2).sum(axis=1)
            + EFFORT_WEIGHT * ((actions - trim_action) ** 2).sum(axis=1))
    return HOVER_BONUS * in_hover(states) + np.exp(-cost) - TERMINATION_PENALTY * np.asarray(terminated)


def out_of_bounds(states: np.ndarray, targets: np.ndarray, ground: float) -> list[str]:
    """Per state, why it ends the episode ("" where it does not), beyond a plant failure."""
    far = distances(states, targets) > MAX_OFFSET
    tilted = np.cos(states[:, PHI]) * np.cos(states[:, THETA]) < 0.0
    grounded = states[:, Z] >= ground
    reasons = []
    for i in range(len(states)):
        if grounded[i]:
            reasons.append(f"reached the ground, {ground:g} m below the start height z = 0")
        elif tilted[i]:
            reasons.append("tilted beyond pi/2 (cos phi cos theta < 0)")
        elif far[i]:
            reasons.append(f"more than {MAX_OFFSET:g} m from the target")
        else:
            reasons.append("")
    return reasons


def checked_envelope(envelope) -> Envelope:
    """An envelope the environments can draw starts from: one of start ranges only."""
    if not isinstance(envelope, Envelope):
        raise InputError(f"envelope must be an mjheli.campaigns.envelope.Envelope, got {type(envelope).__name__}")
    if envelope.parameters or envelope.conditions:
        raise InputError("the environments draw only starts from an envelope: give one without [parameters] and [conditions] "
                         "(fly spread parameters with params=, wind with conditions=)")
    return envelope


def checked_box(box) -> np.ndarray:
    """A target box: three half-widths >= 0 [m] (north, east, down)."""
    half_widths = checked_vector(box, ("north", "east", "down"), "target_box")
    if (half_widths < 0.0).any() or (half_widths > MAX_OFFSET).any():
        raise InputError(f"target_box half-widths must lie in [0, {MAX_OFFSET:g}] m, got {half_widths.tolist()}")
    return half_widths


RESET_OPTIONS = ("envelope", "start", "target")


def episode_start(rng: np.random.Generator, options, envelope: Envelope, target_box: np.ndarray, trim_state: np.ndarray,
                  params: Params, ground: float) -> tuple[np.ndarray, np.ndarray]:
    """The start state (N_STATES) and target (3) of an episode: the start drawn uniformly from the
    envelope's start ranges (or options["start"], offsets from trim as in `initial_state`), the target
    uniformly from +-target_box about the origin (or options["target"]). Draws from `rng` in that order,
    only what the options leave open."""
    options = {} if options is None else options
    if not isinstance(options, Mapping):
        raise InputError(f"reset options must be a mapping, got {options!r}")
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise InputError(f"unknown reset option(s) {', '.join(unknown)}: the options are {', '.join(RESET_OPTIONS)}")
    if "start" in options:
        start = initial_state(options["start"], params)
    else:
        chosen = checked_envelope(options.get("envelope", envelope))
        dimensions = chosen.dimensions
        low, high = np.array([d[2] for d in dimensions]), np.array([d[3] for d in dimensions])
        values = low + rng.random(len(dimensions)) * (high - low)
        start = chosen.starts(values[np.newaxis], trim_state)[0]
    if "target" in options:
        target = checked_vector(options["target"], ("north", "east", "down"), "the target")
    else:
        target = (2.0 * rng.random(3) - 1.0) * target_box
    if start[Z] >= ground or target[2] >= ground:
        raise InputError(f"the start (z = {start[Z]:g} m) and the target (z = {target[2]:g} m) must lie above the ground at "
                         f"z = {ground:g} m (NED, down positive)")
    return start, target
