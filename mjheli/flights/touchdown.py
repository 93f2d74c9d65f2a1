"""How a take-off and a landing went: the figures a flight's summary prints and the judged landings check.

From a `Trajectory` flown with a `mjheli.control.phases.FlightPlan` (its `Mission.phase`,
`height_over_ground` and true states):

- lift-off: the first sample of the "climb" phase (the skids off the ground for
  `LIFTOFF_SAMPLES` samples, counted from the first of them);
- touchdown: the first sample of the "down" phase, the first with a skid on the ground. Its
  speeds are the true ones at the last sample in the air and at that one, the larger of the two
  (the contact began within the 20 ms between them, and the springs slow the helicopter from then);
  its position error is the horizontal distance of the true COG from the landing point then;
- bounce: how high the skids' lowest point rises over the ground after the touchdown (0 when it
  never leaves it: the skids stay pressed in);
- the largest roll and pitch while a skid is on the ground, before the take-off and after the touchdown.

`exceeded` judges a touchdown by the limits of issue 24 (`LIMITS`), which the judged landings
(tests/test_landing.py) and the landing campaigns (`mjheli campaign --mission`) hold it to;
`landing_outcome` names the result as a campaign's row does (`LANDING_OUTCOMES`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mjheli.control.phases import LIFTOFF_SAMPLES, landing_point
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.frames import body_to_earth, rotate
from mjheli.physics.state import EULER, PHI, POSITION, THETA, VELOCITY

# The judged landing's limits (issue 24).
# "No tip-over" is a lean of at most 10 deg on the skids (tests/test_landing.py's judgement): the
# COG passes over a skid, 0.35 m out at 0.55 m over the ground (models/r50.xml), only at
# atan(0.35 / 0.55) = 32 deg of roll, so a helicopter within 10 deg still stands.
LIMITS = {  # figure -> (limit, whether the figure must stay below it rather than at most at it, the limit in words)
    "vertical_speed": (0.5, False, "at most 0.5 m/s down"),
    "horizontal_speed": (0.3, False, "at most 0.3 m/s across"),
    "position_error": (0.5, False, "within 0.5 m of the landing point"),
    "bounce": (0.02, True, "under 2 cm"),
    "ground_roll": (math.radians(10.0), True, "under 10 deg on the ground (no tip-over)"),
    "ground_pitch": (math.radians(10.0), True, "under 10 deg on the ground (no tip-over)"),
}
# A landing campaign's outcomes of a flight that flew to its end (its failures are those of
# `mjheli.flights.batch.REASONS`, and "never": it did not touch down by the end).
LANDING_OUTCOMES = {
    "landed": "touched down within the limits",
    "rough landing": "touched down outside the limits",
    "tipped over": "its fuselage touched the ground",
}


@dataclasses.dataclass(frozen=True)
class Touchdown:
    """A flight's take-off and landing figures; nan where the flight had no such event."""

    liftoff_time: float  # s
    touchdown_time: float  # s
    vertical_speed: float  # m/s, down, at the touchdown
    horizontal_speed: float  # m/s at the touchdown
    position_error: float  # m, horizontal, from the landing point
    bounce: float  # m, the skids' largest height over the ground after the touchdown
    ground_roll: float  # rad, largest |roll| with a skid on the ground
    ground_pitch: float  # rad, largest |pitch| with a skid on the ground


def _velocity_ned(state: np.ndarray) -> np.ndarray:
    return np.array(rotate(body_to_earth(*map(float, state[EULER])), *map(float, state[VELOCITY])))


def touchdown(trajectory: Trajectory) -> Touchdown:
    """The figures of `trajectory`, flown with a take-off or a landing (`mission.phase` set)."""
    mission = trajectory.mission
    landing = mission.plan.landing
    phase = np.array(mission.phase)
    state = trajectory.state
    climbing, down = np.flatnonzero(phase == "climb"), np.flatnonzero(phase == "down")
    liftoff = trajectory.time[climbing[0]] - (LIFTOFF_SAMPLES - 1) * (trajectory.time[1] - trajectory.time[0]) if len(climbing) \
        else math.nan
    on_ground = (phase == "ground") | (phase == "down")
    roll, pitch = (float(np.abs(state[on_ground, angle]).max()) if on_ground.any() else math.nan for angle in (PHI, THETA))
    if not len(down):
        return Touchdown(liftoff, math.nan, math.nan, math.nan, math.nan, math.nan, roll, pitch)
    first = down[0]
    velocities = [_velocity_ned(state[row]) for row in (first - 1, first)]
    error = float(np.hypot(*(state[first, POSITION][:2] - landing_point(landing, trajectory.state[0, POSITION]))))
    return Touchdown(
        liftoff, float(trajectory.time[first]), max(v[2] for v in velocities), max(float(np.hypot(*v[:2])) for v in velocities),
        error, max(float(mission.height_over_ground[first:].max()), 0.0), roll, pitch,
    )


def summary_lines(trajectory: Trajectory) -> list[str]:
    """The take-off's and the landing's figures as the summary of a flight prints them, a line each."""
    figures = touchdown(trajectory)
    plan = trajectory.mission.plan
    lines = []
    if plan.takeoff is not None:
        lines.append("lift-off: " + ("none" if math.isnan(figures.liftoff_time) else f"at t = {figures.liftoff_time:.2f} s"))
    if plan.landing is not None:
        if math.isnan(figures.touchdown_time):
            lines.append("touchdown: none within the flight (fly longer: --duration)")
        else:
            lines.append(f"touchdown: at t = {figures.touchdown_time:.2f} s, {figures.vertical_speed:.2f} m/s down, "
                         f"{figures.horizontal_speed:.2f} m/s horizontal, {figures.position_error:.2f} m from the landing point; "
                         f"bounce {100 * figures.bounce:.1f} cm")
    if not math.isnan(figures.ground_roll):
        lines.append(f"on the ground: largest roll {math.degrees(figures.ground_roll):.2f} deg, "
                     f"largest pitch {math.degrees(figures.ground_pitch):.2f} deg")
    return lines


def exceeded(figures: Touchdown) -> list[str]:
    """The limits (`LIMITS`) a touchdown's figures break, each in words with its value; [] for a
    judged landing. A NaN figure breaks its limit (no touchdown, or no time on the ground)."""
    broken = []
    for name, (limit, below, words) in LIMITS.items():
        value = getattr(figures, name)
        if not (value < limit if below else value <= limit):
            shown = (f"{math.degrees(value):.2f} deg" if name.startswith("ground_") else
                     f"{100 * value:.2f} cm" if name == "bounce" else f"{value:.3f} m" if name == "position_error" else f"{value:.3f} m/s")
            broken.append(f"{name.replace('_', ' ')} {shown}, not {words}")
    return broken


def landing_outcome(figures: Touchdown) -> str:
    """"landed" or "rough landing" (`exceeded`) for a flight that touched down, "never" for one that did not."""
    if math.isnan(figures.touchdown_time):
        return "never"
    return "rough landing" if exceeded(figures) else "landed"
