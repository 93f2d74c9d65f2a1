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
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from mjheli.control.phases import LIFTOFF_SAMPLES, landing_point
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.frames import body_to_earth, rotate
from mjheli.physics.state import EULER, PHI, POSITION, THETA, VELOCITY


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
