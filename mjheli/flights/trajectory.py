"""A flown trajectory: what the closed loop records at every controller sample."""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """One flight, sampled at the controller's rate (row k is time k * 20 ms).

    `state` is the plant's true state (layout `mjheli.physics.state.STATE_NAMES`); `commanded` the
    controller's output before saturation and `applied` what the plant received (held for the
    next sample period; through servos, what they were asked for); `estimate` the Kalman
    predictor's state estimate, named by `estimate_names`; `measurement` the outputs of
    `mjheli.physics.state.MEASUREMENT_NAMES` as the controller measured them; `mission` what a flight in real
    conditions recorded besides (`mjheli.flights.mission`), None for a flight in the report's conditions.
    """

    time: np.ndarray  # (N,) s
    state: np.ndarray  # (N, N_STATES)
    commanded: np.ndarray  # (N, 4) u_lat, u_long, u_col, u_ped
    applied: np.ndarray  # (N, 4)
    estimate: np.ndarray  # (N, len(estimate_names))
    estimate_names: tuple[str, ...]
    measurement: np.ndarray  # (N, 7)
    plant: str  # "mujoco" or "reference"
    design: str  # "paper" or "derived"
    scenario: int | None = None  # Table 11.5 case, None for a custom start
    mission: Mission | None = None


@dataclasses.dataclass(frozen=True)
class Mission:
    """A flight's conditions and sensors, per controller sample (row k at time k * 20 ms)."""

    air: np.ndarray  # (N, 6) the air's motion at the helicopter, mjheli.physics.state.WIND_NAMES (NED)
    gps_position: np.ndarray  # (N, 3) m NED, the fix delivered by then
    gps_velocity: np.ndarray  # (N, 3) m/s NED
    gyro: np.ndarray  # (N, 3) rad/s body
    accel: np.ndarray  # (N, 3) m/s^2 specific force, body
    heading: np.ndarray  # (N,) rad, the compass
    asked_velocity: np.ndarray  # (N, 3) m/s NED, what the position loop asked (0 without waypoints)
    target: np.ndarray  # (N, 3) m NED, the reference point of the path at that time (nan without waypoints)
    servo: np.ndarray  # (N, 4) the inputs the plant was flying at each sample (the servos' outputs)
    waypoints: np.ndarray | None  # (k, 3) m NED
    # the navigation filter (mjheli.control.navigation) after each sample's update, None with ideal sensors:
    navigation: np.ndarray | None  # (N, 20) its nominal state, NAVIGATION_NAMES (position, velocity, quaternion, biases, drifts)
    navigation_covariance: np.ndarray | None  # (N, 19, 19) its error state's covariance, ERROR_NAMES
    sensor_errors: np.ndarray  # (N, 10) what each reading carried: gyro bias, accelerometer bias, GPS drift (NED), compass drift
    sensors: str  # which sensors: a preset's file, "ideal", or "set in Python"
    conditions: object  # the mjheli.conditions.flight_conditions.Conditions flown in
    # the ground, Conditions.height below z = 0 (docs/model.md section 18):
    height_over_ground: np.ndarray  # (N,) m, the skids' lowest point over the ground (true state; negative: the skids pressed in)
    skid_force: np.ndarray  # (N,) N, the ground's normal force on the skids, summed over their contacts (0 in the air)
    # each skid contact (mjheli.plants.ground.GroundContact), up to SKID_CONTACTS per sample; nan past the sample's own, and
    # wherever the skids were over CONTACT_RANGE of mjheli.flights.mission above the ground (the contacts were not read):
    contact_points: np.ndarray  # (N, SKID_CONTACTS, 3) m NED, where it touches
    contact_forces: np.ndarray  # (N, SKID_CONTACTS, 3) N NED, the ground's whole force on the helicopter there: normal and friction
    ground_effect: np.ndarray  # (N,) the rotor's thrust in ground effect over that in free air at equal power, 1 / k of (18.4)
    phase: tuple[str, ...] | None  # (N,) the phase of mjheli.control.phases.PHASE_NAMES flown; None without a take-off or landing
    plan: object = None  # the mjheli.control.phases.FlightPlan flown, None without a take-off or landing
    faults: tuple = ()  # the mjheli.conditions.sensor_faults.SensorFault injected
    events: tuple = ()  # what the fault monitor found (mjheli.control.fault_detection.FaultEvent), in time order
