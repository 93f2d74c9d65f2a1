"""Position hold and waypoint following: an outer loop around the hover controller.

The report's controller holds velocity (its integrators are on u, v, w and psi), not position.
`Guidance` closes a position loop around it: from the GPS position it asks for a velocity, and the
hover controller flies that velocity as its reference (the controller sees the measured velocity
less the asked one, so its integrators null the difference). This keeps the report's 20 ms
design as it is, with its gains and its guarantees near hover, and adds one proportional gain on
position, whose bandwidth sits well below the velocity loop's.

A path is a list of NED points flown at a speed limit. On a leg from A to B the asked velocity is
the speed along the leg plus `gain` times the cross-track error back onto it (the sum limited to
the speed); a leg ends when the along-track progress reaches B; after the last point, and for a
single point, the helicopter holds: velocity `gain` times the distance to the point, limited to
the speed.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np

from mjheli.errors import InputError
from mjheli.physics.state import checked_number

# How far from the NED origin (where `mjheli.flights.flight.initial_state` starts a flight) a
# waypoint may lie [m]: a model helicopter's field, and far enough inside the float range that
# squared distances stay finite.
MAP_SIZE = 10_000.0


@dataclasses.dataclass(frozen=True)
class Waypoints:
    """Points to fly through, (k, 3) NED [m]; `speed` [m/s] limits the asked horizontal and
    vertical velocity; `gain` [1/s] turns position error into velocity; `heading` [rad] is held
    throughout (None: the heading at the start)."""

    points: np.ndarray
    speed: float = 2.0
    gain: float = 0.6
    heading: float | None = None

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
            checked_number(self.heading, "waypoint heading [rad]")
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


class Guidance:
    """The running outer loop: `velocity(position)` gives the asked NED velocity for the GPS
    position and advances through the legs; `target(position)` the point of the path nearest to
    the helicopter (for cross-track errors and the recording)."""

    def __init__(self, waypoints: Waypoints):
        self.waypoints = waypoints
        self.leg = 0  # flying from points[leg] to points[leg + 1]; holding at the last point when leg == k - 1

    @property
    def holding(self) -> bool:
        return self.leg >= len(self.waypoints.points) - 1

    def _limited(self, velocity: np.ndarray) -> np.ndarray:
        speed = float(np.linalg.norm(velocity))
        limit = self.waypoints.speed
        return velocity if speed <= limit else velocity * (limit / speed)

    def velocity(self, position: np.ndarray) -> np.ndarray:
        points, gain = self.waypoints.points, self.waypoints.gain
        while not self.holding:
            start, end = points[self.leg], points[self.leg + 1]
            leg = end - start
            length = float(np.linalg.norm(leg))
            along = float(np.dot(position - start, leg)) / length if length > 0.0 else length
            if along < length:
                direction = leg / length
                cross = (position - start) - along * direction
                return self._limited(self.waypoints.speed * direction - gain * cross)
            self.leg += 1
        return self._limited(gain * (points[-1] - position))

    def target(self, position: np.ndarray) -> np.ndarray:
        """The nearest point of the current leg (the hold point when holding)."""
        points = self.waypoints.points
        if self.holding:
            return points[-1].copy()
        start, end = points[self.leg], points[self.leg + 1]
        leg = end - start
        length2 = float(np.dot(leg, leg))
        t = 0.0 if length2 == 0.0 else min(max(float(np.dot(position - start, leg)) / length2, 0.0), 1.0)
        return start + t * leg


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
    order), leg by leg as `Guidance` advances: the completed legs' lengths plus the progress along
    the leg it was on; all of them once it reached the last point's leg end."""
    positions = np.asarray(positions, dtype=float)
    guidance = Guidance(waypoints)
    for position in positions:
        guidance.velocity(position)
    lengths = waypoints.leg_lengths
    if guidance.holding:
        return float(lengths.sum())
    start, end = waypoints.points[guidance.leg], waypoints.points[guidance.leg + 1]
    along = float(np.dot(positions[-1] - start, end - start)) / lengths[guidance.leg]  # a leg that is not done has length > 0
    return float(lengths[: guidance.leg].sum()) + min(max(along, 0.0), float(lengths[guidance.leg]))
