"""Position hold and waypoint following: an outer loop around the hover controller.

The report's controller holds velocity (its integrators are on u, v, w and psi), not position.
`Guidance` closes a position loop around it: it plans a reference motion along the path and, from
the GPS position, asks for the reference velocity plus `gain` times the position error; the hover
controller flies that velocity as its reference (the controller sees the measured velocity less
the asked one, so its integrators null the difference), and takes the reference's acceleration and
heading rate as a feedforward (`mjheli.control.controller.update_into`). This keeps the report's
20 ms design as it is, with its gains and its guarantees near hover, and adds one proportional
gain on position, whose bandwidth sits well below the velocity loop's.

The reference never asks more than `GuidanceLimits`: it stops at every corner, since a velocity
that turns at a corner without stopping is an acceleration without bound on the path, and a
rounded turn leaves the path by v^2 / a times (sqrt(2) - 1) at a right angle (1.9 m at 3 m/s and
2 m/s^2, more than the cross-track error a square is judged by); between stops the along-track
speed follows a jerk-limited rest-to-rest profile (`rest_to_rest`), cruising at the speed limit
where the leg is long enough. Legs that go on in the same direction are flown as one. The
heading turns the shorter way to the one asked, at the bounded yaw rate and yaw acceleration,
then holds; or, with `face_course`, turns so at rest before each stretch to the stretch's
course, so that the helicopter flies forward (the scheduled design's trims, `mjheli.control.design`).
"""

from __future__ import annotations

import bisect
import dataclasses
import itertools
import math
from typing import NamedTuple

import numpy as np

from mjheli.errors import InputError
from mjheli.physics.state import checked_number

# How far from the NED origin (where `mjheli.flights.flight.initial_state` starts a flight) a
# waypoint may lie [m]: a model helicopter's field, and far enough inside the float range that
# squared distances stay finite.
MAP_SIZE = 10_000.0
# Legs whose directions differ by less than this [rad] go on without a stop (collinear waypoints).
STRAIGHT_ON = 1e-6
LIMIT_UNITS = {"acceleration": "m/s^2", "jerk": "m/s^3", "yaw_rate": "rad/s", "yaw_acceleration": "rad/s^2"}  # of GuidanceLimits


@dataclasses.dataclass(frozen=True)
class GuidanceLimits:
    """How hard the reference may manoeuvre (each positive and finite).

    acceleration 2 m/s^2: flown as a tilt of atan(2 / 9.81) = 11.5 deg, half the governed
    design's velocity-error bound (2.25 m/s x 0.15 rad per m/s = 0.33 rad, mjheli.control.design),
    leaving the rest for gusts; jerk 2 m/s^3: the tilt then changes at 2 / 9.81 = 0.2 rad/s, the
    roll and pitch rate the derived design's weights accept (DERIVED_STATE_DEVIATION); yaw rate
    0.5 rad/s, likewise its accepted yaw rate (a half turn in 6.3 s); yaw acceleration 0.5 rad/s^2,
    that rate in 1 s, I_zz x 0.5 = 2.2 N m of tail-rotor torque (1.8 N at its 1.2 m arm, a
    tenth of the R-50's hover tail thrust).
    """

    acceleration: float = 2.0  # m/s^2
    jerk: float = 2.0  # m/s^3
    yaw_rate: float = 0.5  # rad/s
    yaw_acceleration: float = 0.5  # rad/s^2

    def __post_init__(self) -> None:
        for name, unit in LIMIT_UNITS.items():
            value = getattr(self, name)
            if not checked_number(value, f"guidance limit {name} [{unit}]") > 0.0:
                raise InputError(f"guidance limit {name} must be positive, got {value!r} {unit}")


def checked_heading(value) -> float:
    """A heading to hold [rad], within +-2 pi (beyond it a heading is likely degrees)."""
    heading = checked_number(value, "heading [rad]")
    if abs(heading) > 2.0 * math.pi:
        raise InputError(f"heading must be in rad within +-2 pi (6.28319), got {value!r}; degrees? {value!r} deg is "
                         f"{math.radians(heading):.6g} rad")
    return heading


@dataclasses.dataclass(frozen=True)
class Waypoints:
    """Points to fly through, (k, 3) NED [m]; `speed` [m/s] limits the asked horizontal and
    vertical velocity; `gain` [1/s] turns position error into velocity; `heading` [rad] is turned
    to from `turn_time` [s] on and then held (None: the heading at the start), or with
    `face_course` the heading turns at rest before each stretch to its course (a vertical stretch
    keeps the heading); `limits` bound the reference's manoeuvres."""

    points: np.ndarray
    speed: float = 2.0
    gain: float = 0.6
    heading: float | None = None
    turn_time: float = 0.0
    limits: GuidanceLimits = GuidanceLimits()
    face_course: bool = False

    def __post_init__(self) -> None:
        try:
            points = np.array(self.points, dtype=float)
        except (TypeError, ValueError, OverflowError):
            points = np.empty((0, 3))  # refused below
        if points.ndim == 1:
            points = points.reshape(1, -1)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0 or not np.isfinite(points).all():
            raise InputError(f"waypoints must be finite NED points, one (north, east, down) row each, got {self.points!r}")
        distance = [math.hypot(*point) for point in points]  # hypot: no overflow on the way, however far
        if max(distance) > MAP_SIZE:
            far = int(np.argmax(distance))
            raise InputError(f"waypoint ({', '.join(f'{x:.6g}' for x in points[far])}) is {distance[far]:.6g} m from the "
                             f"origin, beyond the {MAP_SIZE:g} m of the map")
        for name in ("speed", "gain"):
            if not checked_number(getattr(self, name), f"waypoint {name}") > 0.0:
                raise InputError(f"waypoint {name} must be positive, got {getattr(self, name)!r}")
        if self.heading is not None:
            checked_heading(self.heading)
        if not checked_number(self.turn_time, "the turn's start time [s]") >= 0.0:
            raise InputError(f"the turn's start time must not be negative, got {self.turn_time!r} s")
        if not isinstance(self.limits, GuidanceLimits):
            raise InputError(f"waypoint limits must be GuidanceLimits, got {self.limits!r}")
        if not isinstance(self.face_course, bool):
            raise InputError(f"waypoint face_course must be True or False, got {self.face_course!r}")
        if self.face_course and (self.heading is not None or self.turn_time):
            raise InputError("waypoints that face their course turn at each stretch: give no heading or turn time besides")
        object.__setattr__(self, "points", points)

    @classmethod
    def hold(cls, point, **options) -> Waypoints:
        return cls(np.array(point, dtype=float).reshape(1, 3), **options)

    @classmethod
    def square(cls, side: float, start, **options) -> Waypoints:
        """A square of `side` m (> 0) flown from `start` north, east, south and west back to `start`."""
        if not checked_number(side, "a square's side [m]") > 0.0:
            raise InputError(f"a square's side must be positive, got {side!r} m")
        start = np.array(start, dtype=float)
        corners = [(0, 0), (side, 0), (side, side), (0, side), (0, 0)]
        return cls(np.array([start + np.array([n, e, 0.0]) for n, e in corners]), **options)

    @property
    def leg_lengths(self) -> np.ndarray:
        """(k - 1,) length of each leg [m], from one point to the next."""
        return np.linalg.norm(np.diff(self.points, axis=0), axis=1)


class Profile:
    """A rest-to-rest motion over `distance` (>= 0) as segments of constant jerk: `at(t)` gives
    (distance covered, speed, acceleration, jerk) at time t from its start; before it all 0,
    after it (distance, 0, 0, 0)."""

    def __init__(self, distance: float, segments: list[tuple[float, float, float]]):
        """`segments`: (duration, acceleration at its start, jerk) each, in order."""
        self.distance = distance
        self._starts, self._states, self._jerks = [0.0], [], []
        s = v = 0.0
        for duration, a, jerk in segments:
            if duration <= 0.0:
                continue
            self._states.append((s, v, a))
            self._jerks.append(jerk)
            s, v = _advance(s, v, a, jerk, duration)[:2]
            self._starts.append(self._starts[-1] + duration)

    @property
    def duration(self) -> float:
        return self._starts[-1]

    def at(self, t: float) -> tuple[float, float, float, float]:
        if t <= 0.0:
            return 0.0, 0.0, 0.0, 0.0
        if t >= self.duration:
            return self.distance, 0.0, 0.0, 0.0
        k = bisect.bisect_right(self._starts, t) - 1
        s, v, a = self._states[k]
        return (*_advance(s, v, a, self._jerks[k], t - self._starts[k]), self._jerks[k])


def _advance(s: float, v: float, a: float, jerk: float, t: float) -> tuple[float, float, float]:
    """(s, v, a) after t of constant jerk."""
    return s + t * (v + t * (a / 2.0 + t * jerk / 6.0)), v + t * (a + t * jerk / 2.0), a + t * jerk


def rest_to_rest(distance: float, speed: float, acceleration: float, jerk: float = math.inf) -> Profile:
    """The quickest motion over `distance` from rest to rest with |speed|, |acceleration| and
    |jerk| (inf: acceleration steps, a trapezoidal speed) within the limits: the acceleration
    ramps at the jerk limit to its peak and back while the speed rises to its peak v, which is the
    speed limit if the distance allows (then it cruises) or else the v whose rise and fall cover
    the distance exactly. A rise to v at peak acceleration a_p takes v / a_p + a_p / jerk and
    covers v / 2 times that (the speed is symmetric about its midpoint), so rise and fall cover
    D(v) = v (v / a_p + a_p / jerk), a_p = min(acceleration, sqrt(v jerk))."""
    if distance == 0.0:
        return Profile(0.0, [])
    ramp = acceleration / jerk  # time to reach the acceleration limit (0 without a jerk limit)

    def covered(v: float) -> float:
        peak = min(acceleration, math.sqrt(v * jerk))
        return v * (v / peak + peak / jerk)

    if covered(speed) <= distance:
        v = speed
    else:
        v = (acceleration / 2.0) * (math.sqrt(ramp * ramp + 4.0 * distance / acceleration) - ramp)  # D(v) = L, a_p = a
        if v < acceleration * ramp:  # the acceleration never reaches its limit: D(v) = 2 v^1.5 / sqrt(jerk)
            v = (distance * math.sqrt(jerk) / 2.0) ** (2.0 / 3.0)
    peak = min(acceleration, math.sqrt(v * jerk))
    rise = peak / jerk  # each ramp of the acceleration
    hold = v / peak - rise  # at the peak acceleration
    cruise = max(distance - covered(v), 0.0) / v
    return Profile(distance, [(rise, 0.0, jerk), (hold, peak, 0.0), (rise, peak, -jerk), (cruise, 0.0, 0.0),
                              (rise, 0.0, -jerk), (hold, -peak, 0.0), (rise, -peak, jerk)])


class Reference(NamedTuple):
    """Where the reference motion is at one time: NED position [m], velocity [m/s],
    acceleration [m/s^2] and jerk [m/s^3], heading [rad], its rate [rad/s] and acceleration [rad/s^2]."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    heading: float
    heading_rate: float
    heading_acceleration: float


class Guidance:
    """The running outer loop, planned at the start (`position`, `heading`): `reference(t)` is
    the reference motion t seconds into the flight, `velocity(reference, position)` the velocity
    asked of the hover controller at the GPS position."""

    def __init__(self, waypoints: Waypoints, position, heading: float):
        self.waypoints = waypoints
        limits = waypoints.limits
        self._stretches = []  # (start time, start point, unit direction, Profile) of each straight stretch
        self._turns = []  # (start time, heading at its start, sign, Profile) of each turn of the heading
        time, course = 0.0, float(heading)
        for start, end in _straight_stretches(np.vstack([np.asarray(position, dtype=float), waypoints.points])):
            length = float(np.linalg.norm(end - start))
            if waypoints.face_course:  # turn at rest to the stretch's course first
                north, east = end[:2] - start[:2]
                turn_time, before = time, course
                course = math.atan2(east, north) if math.hypot(north, east) > STRAIGHT_ON * length else course
                time += self._add_turn(turn_time, before, math.remainder(course - before, 2.0 * math.pi))
            profile = rest_to_rest(length, waypoints.speed, limits.acceleration, limits.jerk)
            self._stretches.append((time, start, (end - start) / length, profile))
            time += profile.duration
        self._end = waypoints.points[-1]
        if not waypoints.face_course:
            turn = 0.0 if waypoints.heading is None else math.remainder(waypoints.heading - heading, 2.0 * math.pi)  # the shorter way
            self._add_turn(waypoints.turn_time, float(heading), turn)
        elif not self._turns:  # no stretch: hold the heading
            self._add_turn(0.0, float(heading), 0.0)

    def _add_turn(self, start: float, heading: float, turn: float) -> float:
        """Plan a turn by `turn` [rad] from `heading` at time `start` [s]; its duration."""
        profile = rest_to_rest(abs(turn), self.waypoints.limits.yaw_rate, self.waypoints.limits.yaw_acceleration)
        self._turns.append((start, heading, math.copysign(1.0, turn), profile))
        return profile.duration

    @property
    def path_duration(self) -> float:
        """When the reference comes to rest at the last point [s]."""
        if not self._stretches:
            return 0.0
        start, _, _, profile = self._stretches[-1]
        return start + profile.duration

    def reference(self, time: float) -> Reference:
        position, motion = self._end.copy(), np.zeros((3, 3))  # velocity, acceleration, jerk
        for start, point, direction, profile in reversed(self._stretches if time < self.path_duration else []):
            if time >= start or start == self._stretches[0][0]:  # the first stretch also before it starts
                s, *rates = profile.at(time - start)
                position, motion = point + s * direction, np.outer(rates, direction)
                break
        start, before, sign, turn = next((t for t in reversed(self._turns) if time >= t[0]), self._turns[0])
        angle, rate, acceleration, _ = turn.at(time - start)
        heading = math.remainder(before + sign * angle, 2.0 * math.pi)
        return Reference(position, *motion, heading, sign * rate, sign * acceleration)

    def velocity(self, reference: Reference, position: np.ndarray) -> np.ndarray:
        """The reference velocity plus `gain` times the error against the reference position,
        limited to the speed."""
        asked = reference.velocity + self.waypoints.gain * (reference.position - position)
        speed, limit = float(np.linalg.norm(asked)), self.waypoints.speed
        return asked if speed <= limit else asked * (limit / speed)


def _straight_stretches(points: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, end) of each stretch of the polyline through `points` flown without a stop:
    repeated points dropped, legs that go on in the same direction joined."""
    distinct = [points[0]]
    for point in points[1:]:
        if np.linalg.norm(point - distinct[-1]) > 0.0:
            distinct.append(point)
    stretches: list[list[np.ndarray]] = []
    for start, end in itertools.pairwise(distinct):
        if stretches:
            before, leg = stretches[-1][1] - stretches[-1][0], end - start
            cosine = float(np.dot(before / np.linalg.norm(before), leg / np.linalg.norm(leg)))
            if math.acos(min(max(cosine, -1.0), 1.0)) < STRAIGHT_ON:
                stretches[-1][1] = end
                continue
        stretches.append([start, end])
    return [(start, end) for start, end in stretches]


def path_error(positions: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Each position's horizontal distance [m] to the polyline through `points` (NED): the
    cross-track error of a path, or the hold error for a single point."""
    positions, points = np.asarray(positions, dtype=float)[:, :2], np.asarray(points, dtype=float)[:, :2]
    if len(points) == 1:
        return np.linalg.norm(positions - points[0], axis=1)
    best = np.full(len(positions), np.inf)
    for start, end in itertools.pairwise(points):
        leg = end - start
        length2 = float(np.dot(leg, leg))
        t = np.zeros(len(positions)) if length2 == 0.0 else np.clip((positions - start) @ leg / length2, 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(positions - (start + t[:, None] * leg), axis=1))
    return best


def path_progress(positions: np.ndarray, waypoints: Waypoints) -> float:
    """How far along the legs of `waypoints` [m] the helicopter got over `positions` (NED, in time
    order), leg by leg: a leg counts as done once the progress along it reaches its end, and
    the progress is the completed legs' lengths plus that along the leg it was on; all of them
    once it reached the last leg's end."""
    points, lengths = waypoints.points, waypoints.leg_lengths
    leg = 0
    for position in np.asarray(positions, dtype=float):
        while leg < len(lengths) and (lengths[leg] == 0.0 or _along(position, points, leg) >= lengths[leg]):
            leg += 1
    if leg == len(lengths):
        return float(lengths.sum())
    along = _along(positions[-1], points, leg)
    return float(lengths[:leg].sum()) + min(max(along, 0.0), float(lengths[leg]))


def _along(position: np.ndarray, points: np.ndarray, leg: int) -> float:
    """Progress [m] of `position` along leg `leg` (of length > 0) from its start."""
    leg_vector = points[leg + 1] - points[leg]
    return float(np.dot(position - points[leg], leg_vector)) / float(np.linalg.norm(leg_vector))
