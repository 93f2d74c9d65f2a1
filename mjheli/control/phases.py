"""Take-off and landing: the guidance phases of a flight that starts and ends on the ground (docs/model.md 18.6).

A `FlightPlan` is a take-off, a path (`Waypoints`, flown by `mjheli.control.guidance.Guidance`), a
hold and a landing, each optional. `Phases` runs it, one 20 ms sample at a time
(`Phases.guide`), from what the flight computer knows: the navigation filter's position and
attitude (RTK: centimetres), and whether a skid touches the ground, read from a landing-gear
switch (`touching`; real helicopters carry one, a weight-on-skids switch; the mission loop reads
it from the plant's skid contacts). The phases, by name (recorded per sample):

- "ground": resting before the take-off. The hover controller is not flown: the skids hold the
  helicopter level, and a controller closing its velocity integrators against the ground would
  wind them up. The cyclic stays at the design's operating point, and the collective
  ramps from flat pitch at `TakeOff.ramp_rate` (`Guide.collective`) until lift-off: no skid
  contact for `LIFTOFF_SAMPLES` samples in a row.
- "climb": the controller flies (from a reset, at lift-off near its operating point) a vertical
  rest-to-rest reference from the lift-off height to `TakeOff.height` at `climb_speed`, holding
  the start's north and east.
- "path": the waypoints from the top of the climb (or from the start, without a take-off); then
  "hold" for `FlightPlan.hold` seconds at the path's end.
- "approach": fly level to above the landing point and settle there for `Landing.settle_time`.
- "descend": descend over the point at `descent_speed`, slowing linearly with height to
  `touchdown_speed` over the `flare_height` above the ground, then at that speed to the ground;
  the vertical velocity is asked directly (no height reference to fight the ground).
- "down": from the first sample with a skid on the ground. The controller is no longer flown:
  the collective ramps from its touchdown value to flat pitch at `Landing.ramp_rate`, the cyclic
  holds its touchdown value, and nothing asks for a position any more.

On the ground (`Guide.collective` not None) the mission loop resets the controller at every
sample and flies the last cyclic with that collective and the pedal that balances the rotors'
torque at it (`mjheli.flights.mission.yaw_balanced_pedal`), recorded in the trajectory's
`applied` inputs and the phase's name.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from mjheli.control.design import SAMPLE_TIME
from mjheli.control.guidance import MAP_SIZE, Guidance, Reference, Waypoints, checked_heading, rest_to_rest
from mjheli.errors import InputError
from mjheli.physics.state import N_STATES, PHI, PSI, THETA, Z, checked_number
from mjheli.plants.ground import SKID_DEFLECTION, SKID_ENDS, SKID_RADIUS
from mjheli.plants.reference import lowest_skid_point

# Lift-off: this many samples (60 ms) without a skid on the ground, so that a skid grazing the
# ground as the weight comes off is not taken for a lift-off.
LIFTOFF_SAMPLES = 3
MAX_TAKEOFF_HEIGHT = 100.0  # m: a model helicopter's flights stay within visual range
PHASE_NAMES = ("ground", "climb", "path", "hold", "approach", "descend", "down")
# The skids' lowest point below the COG when level [m]: the end spheres' centres 0.55 m below it,
# plus their radius (models/r50.xml, `mjheli.plants.ground`).
SKID_DEPTH = float(SKID_ENDS[:, 2].max()) + SKID_RADIUS


def _positive(value, what: str, unit: str) -> float:
    number = checked_number(value, f"{what} [{unit}]")
    if not number > 0.0:
        raise InputError(f"{what} must be positive, got {value!r} {unit}")
    return number


@dataclasses.dataclass(frozen=True)
class TakeOff:
    """Lift off from rest on the skids and climb to `height` [m, the skids over the ground].

    climb_speed 0.5 m/s and a vertical acceleration of 0.5 m/s^2: a gentle climb through the
    ground effect (the thrust there changes by a third over 3 m, docs/model.md 18.4). ramp_rate
    0.05 rad/s: the collective from flat pitch to the hover's 0.103 rad in 2 s, slow enough that
    the helicopter leaves the ground at a small climb speed rather than jumps."""

    height: float
    climb_speed: float = 0.5  # m/s
    acceleration: float = 0.5  # m/s^2
    ramp_rate: float = 0.05  # rad/s of collective

    def __post_init__(self) -> None:
        height = _positive(self.height, "the take-off height", "m")
        if height > MAX_TAKEOFF_HEIGHT:
            raise InputError(f"the take-off height must be at most {MAX_TAKEOFF_HEIGHT:g} m, got {self.height!r} m")
        for name, unit in (("climb_speed", "m/s"), ("acceleration", "m/s^2"), ("ramp_rate", "rad/s")):
            _positive(getattr(self, name), f"the take-off's {name}", unit)


@dataclasses.dataclass(frozen=True)
class Landing:
    """Land at `point` [(north, east) m; None: below where the flight started].

    touchdown_speed 0.1 m/s: a fifth of the 0.5 m/s the judged landings allow, since a downdraft
    in the last centimetres (the Dryden vertical gusts keep sigma_w = 0.1 W20 down to the
    ground, MIL-F-8785C 3.7.2.3) pushed touchdowns up to 0.27 m/s past the asked speed in a 5 m/s
    wind (models/r50.toml, which has no ground effect to cushion it), and the vertical velocity
    loop lags (0.2 m/s behind a sink rate that falls at 0.5 m/s per m);
    the descent slows to it linearly with height from flare_height 1.5 m to slow_height 0.5 m,
    and keeps it below, a second for the loop to settle on it; descent_speed 0.7 m/s above (a
    descent slower than a tenth of the hover's induced velocity, 6.5 m/s, stays clear of the
    vortex ring state); settle_time 4 s over the point before descending (the position loop's
    time constant is 1 / gain = 1.7 s); ramp_rate 0.2 rad/s of collective down after touchdown,
    the hover's collective to flat pitch in half a second, so that the thrust falls below the weight
    before the skids' rebound carries the helicopter up again (at 0.05 rad/s a judged landing in a
    5 m/s wind, touching down at 0.11 m/s, hopped 2.4 cm; at 0.2 rad/s 0.8 cm).
    Below wait_height 0.3 m the last sink waits for a lull, as a pilot does: at full touchdown_speed
    while the horizontal speed is under calm_speed 0.08 m/s, none from twice that, linear between
    (near the ground the Dryden gusts are strongest across, sigma_u = 2 sigma_w at 2 ft, MIL-F-8785C
    3.7.2.3, and the skids' friction takes whatever horizontal speed the helicopter touches down with),
    for at most `patience` 20 s, after which it sinks regardless (the judged landings in a 5 m/s
    wind waited up to 11 s)."""

    point: tuple[float, float] | None = None
    descent_speed: float = 0.7  # m/s
    touchdown_speed: float = 0.1  # m/s
    flare_height: float = 1.5  # m
    slow_height: float = 0.5  # m
    settle_time: float = 4.0  # s
    ramp_rate: float = 0.2  # rad/s
    wait_height: float = 0.3  # m
    calm_speed: float = 0.08  # m/s
    patience: float = 20.0  # s

    def __post_init__(self) -> None:
        if self.point is not None:
            try:
                point = tuple(float(x) for x in self.point)
            except (TypeError, ValueError):
                point = ()
            if len(point) != 2 or not all(math.isfinite(x) for x in point):
                raise InputError(f"the landing point must be (north, east) in m, got {self.point!r}")
            if math.hypot(*point) > MAP_SIZE:
                raise InputError(f"the landing point ({point[0]:.6g}, {point[1]:.6g}) is {math.hypot(*point):.6g} m from the origin, "
                                 f"beyond the {MAP_SIZE:g} m of the map")
            object.__setattr__(self, "point", point)
        for name, unit in (("descent_speed", "m/s"), ("touchdown_speed", "m/s"), ("flare_height", "m"), ("slow_height", "m"),
                           ("ramp_rate", "rad/s"), ("wait_height", "m"), ("calm_speed", "m/s")):
            _positive(getattr(self, name), f"the landing's {name}", unit)
        for name in ("settle_time", "patience"):
            if not checked_number(getattr(self, name), f"the landing's {name} [s]") >= 0.0:
                raise InputError(f"the landing's {name} must not be negative, got {getattr(self, name)!r} s")
        if not self.slow_height < self.flare_height:
            raise InputError(f"the landing's slow_height ({self.slow_height:g} m) must lie below its flare_height "
                             f"({self.flare_height:g} m)")
        if self.touchdown_speed > self.descent_speed:
            raise InputError(f"the landing's touchdown_speed ({self.touchdown_speed:g} m/s) must not exceed its descent_speed "
                             f"({self.descent_speed:g} m/s)")


@dataclasses.dataclass(frozen=True)
class FlightPlan:
    """What a flight does in order: take off, fly `waypoints`, hold `hold` s, land; each optional."""

    takeoff: TakeOff | None = None
    waypoints: Waypoints | None = None
    hold: float = 0.0  # s at the path's end (or the climb's top) before the landing
    landing: Landing | None = None

    def __post_init__(self) -> None:
        if not checked_number(self.hold, "the hold's duration [s]") >= 0.0:
            raise InputError(f"the hold's duration must not be negative, got {self.hold!r} s")

    @property
    def on_ground(self) -> bool:
        """Whether the flight starts or ends on the ground."""
        return self.takeoff is not None or self.landing is not None


class Guide(NamedTuple):
    """What the phases ask at one sample: the phase's name; in the air the reference (for its
    heading, acceleration and their rates, and its position as the target) and the velocity to
    fly (NED m/s); on the ground the collective to fly instead of the controller's (rad)."""

    phase: str
    reference: Reference | None
    asked: np.ndarray
    collective: float | None


def skid_height(ground: float, position, phi: float, theta: float) -> float:
    """How high the skids' lowest point is over a ground at NED z `ground` [m] (negative: pressed in)."""
    state = np.zeros(N_STATES)
    state[Z], state[PHI], state[THETA] = float(position[2]), phi, theta
    return ground - lowest_skid_point(state, SKID_ENDS, SKID_RADIUS)


def resting_z(ground: float) -> float:
    """The NED z of the COG of the helicopter at rest, level on its skids, on a ground at NED z `ground`:
    the skids' depth below the COG less their static deflection under the weight (docs/model.md 18.2)."""
    return ground - (SKID_DEPTH - SKID_DEFLECTION)


def resting_state(ground: float, heading: float = 0.0) -> np.ndarray:
    """The state (N_STATES,) of the helicopter at rest on level ground at NED z `ground`, at
    `heading` [rad], over the origin: level, still, the rotor's flapping at rest (flat pitch gives
    no thrust to tilt it, docs/model.md 18.2), the COG at `resting_z`."""
    state = np.zeros(N_STATES)
    state[Z], state[PSI] = resting_z(checked_number(ground, "the ground's NED height z [m]")), checked_heading(heading)
    return state


def landing_point(landing: Landing, start) -> np.ndarray:
    """Where `landing` puts the helicopter down, (north, east) [m]: its point, or below the `start` (NED)."""
    return np.asarray(start, dtype=float)[:2].copy() if landing.point is None else np.array(landing.point)


DOWN_TIME = 2.0  # s the planned duration gives the helicopter on the ground at flat pitch, resting


def planned_duration(plan: FlightPlan, start, heading: float, ground: float, collective_range: tuple[float, float]) -> float:
    """How long [s] `Phases` takes to fly `plan` from `start` (NED) at `heading`, at most: the collective
    ramps over its whole range before the lift-off and after the touchdown, each phase takes
    its reference's time, the descent its speeds' (over the flare's span f the sink rate v falls
    linearly with the height h, dh / v integrates to f / (v_d - v_t) ln(v_d / v_t)), the longest
    wait for a lull (`Landing.patience`) and DOWN_TIME at rest."""
    travel = collective_range[1] - collective_range[0]
    position = np.asarray(start, dtype=float)
    seconds = 0.0
    if plan.takeoff is not None:
        takeoff = plan.takeoff
        top = np.r_[position[:2], ground - takeoff.height - SKID_DEPTH]
        seconds += travel / takeoff.ramp_rate + rest_to_rest(abs(position[2] - top[2]), takeoff.climb_speed,
                                                             takeoff.acceleration).duration
        position = top
    path = Guidance(plan.waypoints or Waypoints.hold(position), position, heading)
    seconds += path.path_duration
    if plan.landing is None:
        return seconds + plan.hold
    landing = plan.landing
    end = path.waypoints.points[-1]
    approach = Guidance(Waypoints(np.r_[landing_point(landing, start), end[2]], speed=path.waypoints.speed), end, heading)
    height = ground - end[2] - SKID_DEPTH
    v_d, v_t, flare = landing.descent_speed, landing.touchdown_speed, landing.flare_height - landing.slow_height
    flaring = flare / v_t if v_d == v_t else flare / (v_d - v_t) * math.log(v_d / v_t)
    descent = max(height - landing.flare_height, 0.0) / v_d + flaring + landing.slow_height / v_t
    return (seconds + plan.hold + approach.path_duration + landing.settle_time + descent + landing.patience + travel / landing.ramp_rate
            + DOWN_TIME)


class Phases:
    """A `FlightPlan` flown from `position` (NED) and `heading` over a ground at NED z `ground`, with
    the collective's range (flat pitch, full) of the design."""

    def __init__(self, plan: FlightPlan, position, heading: float, ground: float, collective_range: tuple[float, float]):
        self.plan = plan
        self.ground = ground
        self._flat, self._full = collective_range
        self._start = np.asarray(position, dtype=float).copy()
        self._heading = float(heading)
        self._landing_point = None if plan.landing is None else landing_point(plan.landing, self._start)
        self.phase = "ground" if plan.takeoff is not None else "path"
        self._since = 0.0  # when the phase began [s]
        self._airborne = 0  # samples in a row without skid contact, on the ground before the take-off
        self._collective = self._flat  # on the ground: the collective flown
        self._guidance = None if plan.takeoff is not None else self._path_guidance(self._start)
        self._climb = None
        self._path_since = 0.0  # when the path began [s]
        self._waiting_since = math.inf  # when the descent came below the landing's wait_height [s]

    def _path_guidance(self, position: np.ndarray) -> Guidance:
        waypoints = self.plan.waypoints or Waypoints.hold(position)
        return Guidance(waypoints, position, self._heading)

    def _begin(self, phase: str, time: float) -> None:
        self.phase, self._since = phase, time

    def guide(self, time: float, position, velocity, attitude, touching: bool, collective: float) -> Guide:
        """The phase and what it asks at `time` [s], from the navigated `position` and `velocity` (NED)
        and `attitude` (Euler), whether a skid `touching` the ground, and the `collective` flown since the last sample."""
        position = np.asarray(position, dtype=float)
        if self.phase == "ground":
            self._airborne = 0 if touching else self._airborne + 1
            if self._airborne < LIFTOFF_SAMPLES:
                self._collective = min(self._flat + self.plan.takeoff.ramp_rate * time, self._full)
                return Guide("ground", None, np.zeros(3), self._collective)
            self._begin("climb", time)
            takeoff = self.plan.takeoff
            top = self.ground - takeoff.height - SKID_DEPTH
            self._climb = (position[2], top, rest_to_rest(abs(position[2] - top), takeoff.climb_speed, takeoff.acceleration))
        if self.phase == "down" or (touching and self.phase == "descend"):
            if self.phase != "down":
                self._begin("down", time)
                self._collective = collective
            self._collective = max(self._collective - self.plan.landing.ramp_rate * SAMPLE_TIME, self._flat)
            return Guide("down", None, np.zeros(3), self._collective)
        if self.phase == "climb":
            bottom, top, profile = self._climb
            s, v, a, jerk = profile.at(time - self._since)
            sign = math.copysign(1.0, top - bottom)
            point = np.r_[self._start[:2], bottom + sign * s]
            reference = Reference(point, np.r_[0.0, 0.0, sign * v], np.r_[0.0, 0.0, sign * a], np.r_[0.0, 0.0, sign * jerk],
                                  self._heading, 0.0, 0.0)
            if time - self._since >= profile.duration:
                self._begin("path", time)
                self._path_since = time
                self._guidance = self._path_guidance(point)
            return self._flown("climb", reference, position, self.plan.takeoff.climb_speed)
        if self.phase in ("path", "hold"):
            elapsed = time - self._path_since
            reference = self._guidance.reference(elapsed)
            if self.phase == "path" and elapsed >= self._guidance.path_duration and self.plan.landing is not None:
                self._begin("hold", self._path_since + self._guidance.path_duration)
            if self.phase == "hold" and time - self._since >= self.plan.hold:
                self._begin("approach", time)
                above = np.r_[self._landing_point, reference.position[2]]
                self._guidance = Guidance(Waypoints(above, speed=self._guidance.waypoints.speed), reference.position,
                                          reference.heading)
                self._heading = reference.heading
            else:
                return self._flown(self.phase, reference, position, self._guidance.waypoints.speed)
        if self.phase == "approach":
            elapsed = time - self._since
            reference = self._guidance.reference(elapsed)
            if elapsed < self._guidance.path_duration + self.plan.landing.settle_time:
                return self._flown("approach", reference, position, self._guidance.waypoints.speed)
            self._begin("descend", time)
        return self._descend(time, position, velocity, attitude)

    def _descend(self, time: float, position: np.ndarray, velocity, attitude) -> Guide:
        landing = self.plan.landing
        height = skid_height(self.ground, position, attitude[0], attitude[1])
        share = min(max((height - landing.slow_height) / (landing.flare_height - landing.slow_height), 0.0), 1.0)  # 1 above the flare
        sink = landing.touchdown_speed + (landing.descent_speed - landing.touchdown_speed) * share
        if height < landing.wait_height:
            self._waiting_since = min(self._waiting_since, time)
            if time - self._waiting_since < landing.patience:
                across = float(np.hypot(velocity[0], velocity[1]))
                sink *= min(max(2.0 - across / landing.calm_speed, 0.0), 1.0)
        point = np.r_[self._landing_point, position[2]]
        reference = Reference(point, np.r_[0.0, 0.0, sink], np.zeros(3), np.zeros(3), self._heading, 0.0, 0.0)
        return self._flown("descend", reference, position, self._guidance.waypoints.speed, vertical=sink)

    def _flown(self, phase: str, reference: Reference, position: np.ndarray, speed: float, vertical: float | None = None) -> Guide:
        """The reference velocity plus the position loop's gain times the error; the horizontal part
        within `speed`, the vertical within the climb's or, descending, exactly `vertical`."""
        gain = self._guidance.waypoints.gain if self._guidance is not None else Waypoints.gain
        asked = reference.velocity + gain * (reference.position - position)
        horizontal = float(np.hypot(*asked[:2]))
        if horizontal > speed:
            asked[:2] *= speed / horizontal
        if vertical is not None:
            asked[2] = vertical
        elif self.plan.takeoff is not None:
            bound = self.plan.takeoff.climb_speed
            asked[2] = min(max(asked[2], -bound), bound)
        return Guide(phase, reference, asked, None)
