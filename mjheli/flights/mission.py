"""Flights in real conditions: wind and turbulence, sensors, servos, and position guidance.

`fly_mission` is `mjheli.flights.flight.fly` with the report's idealisations made optional. Each 20 ms
sample it

1. reads the sensors (`mjheli.conditions.sensors`) from the true state and, with real sensors, updates
   the navigation filter (`mjheli.control.navigation`) with them; the controller's measurement is the
   filter's: body velocity (its NED velocity turned by its attitude), rates (the gyros less its
   bias estimate) and heading;
2. with `Waypoints`, asks the position loop (`mjheli.control.guidance`) for a velocity from the
   filter's position, and hands the hover controller the measured velocity less the asked one, the
   heading less the reference's (turning at a bounded rate to the one to hold), and the
   reference's acceleration and heading rate, and their rates, as its feedforward; a scheduled
   design (`mjheli.control.design.ScheduledDesign`) flies about the trim of the asked velocity
   (`operating_flight`), the velocity error the deviation from it;
3. commands, saturates, and flies the command for 20 ms through the servos (`Conditions.servos`,
   at the plant's step) in the air of that sample (`mjheli.conditions.flight_conditions`: steady wind at the height
   flown plus Dryden gusts for the height and airspeed flown, held over the sample), which both plants
   take through `set_wind`.

It flies over the ground, `Conditions.height` below z = 0 (`set_ground`): a skid that reaches it ends
the flight with `GroundError` (the MuJoCo plant's contacts, the reference model's own check),
except in a take-off or a landing (a `mjheli.control.phases.FlightPlan`, MuJoCo only), whose
phases override the collective on the ground and are recorded per sample with the height over
the ground, the skids' load, each of their contacts and the ground effect (`mjheli.flights.trajectory.Mission`).

With `Conditions()`, ideal sensors and no waypoints it flies exactly what `fly` flies.

Sensor faults (`mjheli.conditions.sensor_faults`) act on each reading after the sensors; with real
sensors a `mjheli.control.fault_detection.FaultMonitor` tests the readings and the filter's
innovations and, accommodating, excludes the sensor it finds faulty. An IMU axis without data (or
excluded) is read as what the loop knows of it instead: accommodating, a rate from the hover
controller's model-based predictor (its x^(k|k-1), built-in designs; others: the filter's last rate)
or the specific force of unaccelerated flight in the estimated attitude; without accommodation the
axis's last valid value, as a driver that does not check its data would hold it. When the filter no
longer knows its position to its `position_limit` the position loop asks for no velocity and feeds
back no position. The monitor's events are recorded with their delays since the fault's onset.
Without faults, and while the monitor finds nothing, every float is as without it.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from mjheli.conditions.flight_conditions import Conditions, GustStream, ServoBank, air_at, turbulence_warning
from mjheli.conditions.sensor_faults import FaultInjector
from mjheli.conditions.sensors import Reading, Sensors, SensorSpec, read_only
from mjheli.control.controller import SAMPLE_TIME, HoverController
from mjheli.control.design import ControllerDesign, make_design, with_noise
from mjheli.control.fault_detection import IMU_CHANNELS, FaultEvent, FaultMonitor
from mjheli.control.guidance import Guidance, Waypoints
from mjheli.control.interface import OBSERVATION_NAMES, checked_controller, command_of, controller_name
from mjheli.control.navigation import NavigationFilter, rotation
from mjheli.control.phases import FlightPlan, Phases, skid_height
from mjheli.control.trim import trim
from mjheli.errors import ConditionsWarning, GroundError, InputError, MjheliError
from mjheli.flights.closed_loop import MEASURED
from mjheli.flights.flight import checked_duration, steps_per_sample
from mjheli.flights.trajectory import Mission, Trajectory
from mjheli.physics.frames import body_to_earth, rotate, transposed
from mjheli.physics.helicopter import air_relative, rotor_step
from mjheli.physics.params import R50, Params
from mjheli.physics.rotor import ground_effect, hub_height
from mjheli.physics.state import EULER, MEASUREMENT_NAMES, N_STATES, POSITION, RATES, ROTOR_STATES, U_COL, U_PED, VELOCITY, WIND_SIZE
from mjheli.plants.ground import SKID_CONTACTS, SKID_DEFLECTION
from mjheli.plants.registry import Plant

IDEAL = SensorSpec()
START_TOLERANCE = 0.001  # m: how far a resting start may sit from the skids' static deflection
# The predictor's process noise with real sensors: what a gust can do within one 20 ms sample, an
# acceleration of 1 m/s^2 on each velocity and 2 rad/s^2 on each rate, a little on the rotor states,
# and on the attitude the tilt the hover model does not explain (the wind's drag alone asks 2.2 deg
# of pitch at 8 m/s on models/r50-flight.toml), which the predictor then takes from the measured
# velocity within a few samples. More trusts the measurement more and passes each GPS fix's
# correction of the navigation filter's velocity to the servos (the trade measured in docs/model.md
# section 16).
PROCESS_ACCELERATION = 1.0  # m/s^2
PROCESS_ANGULAR_ACCELERATION = 2.0  # rad/s^2
PROCESS_ATTITUDE = 0.01  # rad per sample
PROCESS_ROTOR = 1e-4  # per sample, rotor states' units squared
STILL = Conditions()  # the report's still air, ideal servos


def controller_for(design: str | ControllerDesign, params: Params = R50, sensors: SensorSpec = IDEAL) -> HoverController:
    """A hover controller whose Kalman predictor is designed for `sensors`: as R_ey the variances
    of one sample of GPS velocity (u, v, w), gyro (p, q, r) and the compass's white noise (psi), as
    R_ex the process noise of `PROCESS_ACCELERATION`, `PROCESS_ATTITUDE` etc. Ideal sensors keep the
    design as it is.

    The predictor reads the navigation filter's outputs, whose errors are smaller than these raw
    figures (velocity) or the same (rates: the gyro's white noise stays) but correlated in time;
    the raw variances bound what one sample of them can be off, so the predictor is not asked to
    follow a sample closer than the sensors could measure it."""
    spec = make_design(design, params) if isinstance(design, str) else design
    if sensors.ideal:
        return HoverController(spec)
    variance = sensors.measurement_variance(SAMPLE_TIME)
    per_output = {"u": "gps_velocity", "v": "gps_velocity", "w": "gps_velocity", "p": "gyro", "q": "gyro", "r": "gyro",
                  "psi": "compass"}
    dt = SAMPLE_TIME
    per_state = {name: (PROCESS_ACCELERATION * dt) ** 2 for name in ("u", "v", "w")}
    per_state |= {name: (PROCESS_ANGULAR_ACCELERATION * dt) ** 2 for name in ("p", "q", "r")}
    per_state |= {name: PROCESS_ATTITUDE**2 for name in ("phi", "theta", "psi")}
    R_ex = np.array([per_state.get(name, PROCESS_ROTOR) for name in spec.state_names])
    return HoverController(with_noise(spec, R_ex, np.array([variance[per_output[n]] for n in MEASUREMENT_NAMES])))


def _to_body(phi: float, theta: float, psi: float, vector: np.ndarray) -> np.ndarray:
    return np.array(rotate(transposed(body_to_earth(phi, theta, psi)), *map(float, vector)))


def _wrapped(angle: float) -> float:
    return math.remainder(angle, 2.0 * math.pi)


def imu_means(previous: np.ndarray, state: np.ndarray, g: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The true means an integrating IMU reads over the sample of dt that ends at `state`, (rates [rad/s],
    specific force [m/s^2]) in the body axes at its start, from the states at its two ends.

    A flight controller navigates on its IMU's delta-angle and delta-velocity over each sample (the
    IMU samples at a kHz and sums, coning and sculling compensated), so the rotation Log(R_0' R_1) / dt
    and the velocity change R_0' ((v_1 - v_0) / dt - g) are what it knows, exactly: a navigation
    filter stepping on them has no error from forces that change within the sample (rotor forces
    answer each gust and input step at once).
    """
    start, end = (np.array(body_to_earth(*map(float, s[EULER]))).reshape(3, 3) for s in (previous, state))
    turn = Rotation.from_matrix(start.T @ end).as_rotvec() / dt
    change = (end @ state[VELOCITY] - start @ previous[VELOCITY]) / dt - np.array([0.0, 0.0, g])
    return turn, start.T @ change


def descent_speed(state: np.ndarray) -> float:
    """How fast a state moves down [m/s]: the NED z component of its body velocity (negative climbing)."""
    return float(rotate(body_to_earth(*map(float, state[EULER])), *map(float, state[VELOCITY]))[2])


def operating_flight(asked: np.ndarray, heading: float) -> tuple[float, float]:
    """The steady flight a scheduled design flies about, from the position loop's asked NED velocity
    [m/s] and the path's heading [rad]: (speed, climb), the asked velocity along the heading (its
    trims fly forward at no sideslip; 0 for one asked backwards, which the hover design flies) and
    up."""
    forward = float(asked[0]) * math.cos(heading) + float(asked[1]) * math.sin(heading)
    return max(forward, 0.0), -float(asked[2])


def _operating_velocity(controller: HoverController) -> np.ndarray:
    """The body velocity of the trim a scheduled design flies about [m/s]: fed back on top of the
    velocity error, as the controller takes its measurement whole (0 for the hover designs)."""
    names = controller.estimate_names
    return controller.operating_point[[names.index(name) for name in ("u", "v", "w")]]


def _check_schedule(controller: HoverController, waypoints: Waypoints | None) -> None:
    """A path flown faster than the scheduled design's last trim is refused before it flies."""
    fastest = float(controller.spec.speeds[-1])
    if waypoints is not None and waypoints.speed > fastest:
        raise InputError(f"the scheduled design's trims end at {fastest:g} m/s, and the path asks up to {waypoints.speed:g} m/s: "
                         f"fly at most {fastest:g} m/s, or schedule faster trims (mjheli.control.design.scheduled_design)")


def _check_own(controller, waypoints: Waypoints | None) -> None:
    """A controller of one's own in a mission: the sensors and the filter run at SAMPLE_TIME, so it
    does too; and it holds its own position (the waypoints feed the built-in designs' position loop)."""
    name = controller_name(controller)
    if abs(controller.sample_time - SAMPLE_TIME) > 1e-12:
        raise InputError(f"controller {name} has sample_time {controller.sample_time:g} s: in real conditions the sensors and the "
                         f"navigation filter run at {SAMPLE_TIME:g} s, and so must the controller")
    if waypoints is not None:
        raise InputError(f"controller {name} is given the observation, not the path: waypoints, squares and holds fly the "
                         "built-in designs' position loop")


GROUND_PHASES = ("ground", "climb", "descend", "down")  # where a skid on the ground is a take-off's or a landing's, not a crash
# How close to the ground the skids' lowest point must come [m] before the loop asks the plant for
# its contacts: a flight that stays higher never runs the contact query (an mj_forward), so it
# steps exactly as without it; a tilt that brings the fuselage down brings the skids there first.
CONTACT_RANGE = 0.1


def _skid_contacts(plant: Plant, over_ground: float) -> list:
    """The skids' contacts with the ground (`mjheli.plants.ground.GroundContact`), read where the plant
    has them and the skids are near; a fuselage on the ground is a tip-over, which ends the flight."""
    if over_ground > CONTACT_RANGE or not plant.models_contact:
        return []
    contacts = plant.contacts()
    if any(not contact.part.startswith("skid") for contact in contacts):
        speed = descent_speed(plant.state)
        raise GroundError(f"the {plant.name} helicopter tipped over: its fuselage touched the ground at t = {plant.time:.2f} s",
                          time=plant.time, speed=speed)
    return list(contacts)


def yaw_balanced_pedal(params: Params, inputs: np.ndarray, state: np.ndarray, height: float, limits: np.ndarray) -> float:
    """The pedal at which the rotors' yaw moment vanishes at rest with these cyclic and collective
    `inputs` and the rotor states of `state`, the hub `height` over the ground: what a pilot holds
    on the skids. MuJoCo's friction is a soft constraint, so a steady yaw moment turns the
    helicopter on its skids however large the friction coefficient (docs/model.md 18.6)."""
    def moment(pedal: float) -> float:
        flown = np.array(inputs, dtype=float)
        flown[U_PED] = pedal
        return rotor_step(params, np.zeros(6), state[ROTOR_STATES], flown, height=height).rotor.torque[2]

    lower, upper = map(float, limits[U_PED])
    at_lower, at_upper = moment(lower), moment(upper)
    if at_lower * at_upper > 0.0:  # the pedal cannot balance it: hold the nearer end
        return lower if abs(at_lower) < abs(at_upper) else upper
    return float(brentq(moment, lower, upper, xtol=1e-12))


def check_above_ground(start: np.ndarray, ground: float) -> float:
    """How far the skids of `start` (a state) are pressed into a ground at NED z `ground` [m, negative
    above it]; InputError beyond their static deflection: the ground must lie below the start."""
    depth = -skid_height(ground, start[POSITION], *start[EULER][:2])
    if depth > SKID_DEFLECTION + START_TOLERANCE:
        raise InputError(f"the flight starts with its skids {depth:.3g} m below the ground ({ground:g} m below z = 0): the ground "
                         f"must lie below the start (resting on the skids presses them in by {SKID_DEFLECTION:g} m)")
    return depth


def _check_start(plant: Plant, start: np.ndarray, ground: float, plan: FlightPlan | None, builtin: bool) -> None:
    """A start above the ground (`check_above_ground`), and for a take-off or a landing a plant that
    models the skids' contact and a built-in design (the phases fly its inputs)."""
    depth = check_above_ground(start, ground)
    if plan is None:
        return
    if not plant.models_contact:
        raise InputError(f"the {plant.name} plant models no ground contact: fly take-offs and landings on the mujoco plant")
    if not builtin:
        raise InputError("take-offs and landings fly the built-in designs (the phases override their collective on the ground)")
    if plan.takeoff is not None and depth < -START_TOLERANCE:
        raise InputError(f"a take-off starts resting on the skids, but they are {-depth:.3g} m above the ground: start from "
                         "mjheli.control.phases.resting_state")


def _imu_known(reading: Reading, monitor: FaultMonitor, last_valid: dict, navigation: NavigationFilter, controller,
               g: float) -> Reading:
    """The reading with each IMU axis that has no data or is excluded replaced by what the loop knows of it (see the module
    docstring); `last_valid` keeps each field's newest values with data."""
    fields = {name: np.array(getattr(reading, name), dtype=float) for name in ("gyro", "gyro_mean", "accel", "accel_mean")}
    for axis, channel in enumerate(IMU_CHANNELS):
        kind, i = ("gyro", axis) if axis < 3 else ("accel", axis - 3)
        missing = math.isnan(fields[kind][i])
        if not (missing or (monitor.accommodate and channel in monitor.excluded)):
            continue
        if monitor.accommodate:
            if kind == "gyro":
                if isinstance(controller, HoverController):
                    predicted = controller.estimate[controller.estimate_names.index(("p", "q", "r")[i])]
                else:
                    predicted = navigation.rates[i]
                value = float(predicted + navigation.gyro_bias[i])
            else:
                value = float(rotation(navigation.quaternion).T[i, 2] * -g + navigation.accel_bias[i])
            fields[kind][i] = fields[f"{kind}_mean"][i] = value
        else:
            for name in (kind, f"{kind}_mean"):
                fields[name][i] = last_valid[name][i]
    for name, values in fields.items():
        last_valid[name] = values.copy()
    if all(np.array_equal(values, getattr(reading, name)) for name, values in fields.items()):
        return reading
    return dataclasses.replace(reading, **{name: read_only(values) for name, values in fields.items()})


def _with_delays(events: list[FaultEvent], faults) -> tuple[FaultEvent, ...]:
    """Each event with its delay since the onset of the latest fault begun by then (nan before any: a false alarm)."""
    timed = []
    for event in events:
        begun = [fault.start for fault in faults if fault.start <= event.time + 1e-9]
        timed.append(event.with_delay(event.time - max(begun)) if begun else event)
    return tuple(timed)


def fly_mission(
    plant: Plant, controller, initial_state, duration: float = 30.0, *,
    conditions: Conditions = STILL, sensors: SensorSpec = IDEAL, sensor_seed: int = 0,
    waypoints: Waypoints | None = None, plan: FlightPlan | None = None, scenario: int | None = None,
    faults=(), accommodate: bool = True,
) -> Trajectory:
    """Closed-loop flight in `conditions` with `sensors`, optionally guided through `waypoints` or
    flown by a `plan` (take-off, path, hold, landing; it starts from `mjheli.control.phases.resting_state`
    for a take-off);
    rows at t = 0, 20 ms, ..., duration, with a `Mission` record of the wind, the sensors, the
    servos and the path. Plant errors propagate as in `fly`. Any other `mjheli.control.interface.
    Controller` is given the observation (OBSERVATION_NAMES) from the truth with ideal sensors and
    from the navigation filter otherwise, and its command is clipped to the limits (no waypoints).
    `faults` (`mjheli.conditions.sensor_faults.SensorFault`) act on the sensors, which must then be real;
    `accommodate` False runs the fault tests without excluding anything. An `MjheliError` that ends the flight carries
    the monitor's events until then as `fault_events`."""
    n_rows = round(checked_duration(duration) / SAMPLE_TIME) + 1
    if plan is not None:
        if waypoints is not None:
            raise InputError("a flight plan carries its own waypoints: give them in the FlightPlan, not besides it")
        waypoints = plan.waypoints
        if not plan.on_ground:
            plan = None  # a path alone: the position loop as without a plan
    n_steps = steps_per_sample(plant)
    params = plant.params
    builtin = isinstance(controller, HoverController)
    if not builtin:
        _check_own(checked_controller(controller, plant.timestep), waypoints)
    scheduled = builtin and controller.scheduled
    if scheduled:
        _check_schedule(controller, waypoints)
        climbs = (float(controller.spec.climbs[0]), float(controller.spec.climbs[-1]))
        held_climb = False  # warned once that an asked climb beyond the grid flies its end's trim
    plant.reset(initial_state)
    controller.reset()
    inconsistent = turbulence_warning(conditions)
    if inconsistent:
        warnings.warn(inconsistent, ConditionsWarning, stacklevel=2)
    gusts = GustStream(conditions, SAMPLE_TIME, span=2.0 * params.R)
    reader = Sensors(sensors, seed=sensor_seed, dt=SAMPLE_TIME)
    faults = tuple(faults)
    if faults and sensors.ideal:
        raise InputError("sensor faults act on the readings the navigation filter takes, and ideal sensors run none: "
                         "give real sensors (e.g. the rtk preset)")
    injector = FaultInjector(faults, sensors, sensor_seed, SAMPLE_TIME)
    monitor = FaultMonitor(sensors, SAMPLE_TIME, accommodate=accommodate)
    navigation = NavigationFilter(sensors, params.g, SAMPLE_TIME, gate=monitor.gate)
    last_valid: dict[str, np.ndarray] = {}
    limits = controller.spec.input_limits if builtin else params.input_limits
    resting = controller.spec.model.operating_inputs if builtin else trim(params).inputs
    servos = None if conditions.servos is None else ServoBank(conditions.servos, limits, resting)
    plant.set_ground(conditions.height)
    start = plant.state
    _check_start(plant, start, conditions.height, plan, builtin)
    guidance = None if waypoints is None or plan is not None else Guidance(waypoints, start[POSITION], start[EULER][2])
    phases = None if plan is None else Phases(plan, start[POSITION], start[EULER][2], conditions.height,
                                              tuple(limits[U_COL]))
    flown_last = np.array(resting, dtype=float)  # the inputs of the last sample, which the ground phases hold
    rows = {name: [] for name in ("state", "commanded", "applied", "estimate", "measurement", "air", "gps_position",
                                   "gps_velocity", "gyro", "accel", "heading", "asked", "target", "servo", "navigation",
                                   "navigation_covariance", "sensor_errors", "height_over_ground", "skid_force", "ground_effect")}
    phase_names: list[str] = []
    # each sample's skid contacts, nan past the ones it has: filled only where the loop reads them, near the ground
    contact_points, contact_forces = (np.full((n_rows, SKID_CONTACTS, 3), np.nan) for _ in range(2))
    flown = np.array(resting, dtype=float)
    previous = start  # the state at the last sample, for the IMU's reading over the interval since
    try:
        for row in range(n_rows):
            state = plant.state
            phi, theta, psi = state[EULER]
            over_ground = skid_height(conditions.height, state[POSITION], phi, theta)
            hub = hub_height(params.vector, conditions.height, float(state[POSITION][2]), phi, theta)
            skids = _skid_contacts(plant, over_ground)
            touching = bool(skids)
            for i, contact in enumerate(skids):
                contact_points[row, i], contact_forces[row, i] = contact.point, contact.force
            if touching and (phases is None or phases.phase not in GROUND_PHASES):
                speed = descent_speed(state)
                raise GroundError(f"the {plant.name} flight reached the ground ({conditions.height:g} m below the start) at "
                                  f"t = {row * SAMPLE_TIME:.2f} s, descending at {speed:.2f} m/s, outside a take-off or a landing, "
                                  "so the flight ends there", time=row * SAMPLE_TIME, speed=speed)
            velocity_ned = np.array(rotate(body_to_earth(phi, theta, psi), *state[VELOCITY]))
            height = conditions.height - float(state[POSITION][2])
            airspeed = float(np.linalg.norm(velocity_ned - conditions.wind.at(height)))  # over the steady wind there
            air = air_at(conditions, gusts.sample(height, airspeed), float(state[POSITION][2]))
            body = (*state[VELOCITY], *state[RATES])
            relative = air_relative(transposed(body_to_earth(phi, theta, psi)), air, *map(float, body))
            force = np.array(rotor_step(params, body, state[ROTOR_STATES], flown, air=relative).rotor.force) / params.m
            # the IMU's means over the sample just flown (none before the first: its instant)
            mean_rates, mean_force = (state[RATES], force) if row == 0 else imu_means(previous, state, params.g, SAMPLE_TIME)
            previous = state
            carried = np.r_[reader.gyro_bias, reader.accel_bias, reader.gps_drift, reader.compass_drift]
            reading = injector.apply(reader.read(row * SAMPLE_TIME, state[POSITION], velocity_ned, state[EULER], state[RATES], force,
                                                 mean_rates, mean_force))
            if not sensors.ideal:
                monitor.check(reading)
                reading = _imu_known(reading, monitor, last_valid, navigation, controller, params.g)
            if sensors.ideal:
                measurement, attitude, position = state[MEASURED], (phi, theta, psi), reading.gps_position
                observation = state[: len(OBSERVATION_NAMES)].copy()
                navigated = covariance = None  # no filter runs
            else:
                navigation.update(reading)
                attitude, position = navigation.euler, navigation.position
                measurement = np.r_[navigation.velocity_body(), navigation.rates, attitude[2]]
                observation = np.r_[position, navigation.velocity_body(), attitude, navigation.rates]
                navigated, covariance = navigation.nominal, navigation.covariance
            fed = measurement.copy()
            asked, target, feedforward, reference, collective = np.zeros(3), np.full(3, np.nan), None, None, None
            if phases is not None:
                known_velocity = velocity_ned if sensors.ideal else navigation.velocity
                guide = phases.guide(row * SAMPLE_TIME, position, known_velocity, attitude, touching, float(flown_last[U_COL]))
                reference, asked, collective = guide.reference, guide.asked, guide.collective
                phase_names.append(guide.phase)
            elif guidance is not None:
                reference = guidance.reference(row * SAMPLE_TIME)
                if sensors.ideal or monitor.position_known(row * SAMPLE_TIME, covariance):
                    asked = guidance.velocity(reference, position)
            if scheduled:
                speed, climb = operating_flight(asked, psi if reference is None else reference.heading)
                if not climbs[0] <= climb <= climbs[1] and not held_climb:
                    held_climb = True
                    warnings.warn(f"the path asks a climb of {climb:.3g} m/s at t = {row * SAMPLE_TIME:.2f} s, beyond the scheduled "
                                  f"design's trims ({climbs[0]:g} to {climbs[1]:g} m/s): it flies the nearest", ConditionsWarning,
                                  stacklevel=2)
                controller.operate_at(speed, min(max(climb, climbs[0]), climbs[1]))
            if reference is not None:
                target = reference.position
                fed[:3] -= _to_body(*attitude, asked)
                if scheduled:  # its operating velocity is the asked one: the error is its deviation
                    fed[:3] += _operating_velocity(controller)
                fed[6] = _wrapped(fed[6] - reference.heading)
                feedforward = np.r_[_to_body(*attitude, reference.acceleration), reference.heading_rate,
                                    _to_body(*attitude, reference.jerk), reference.heading_acceleration]
            if collective is not None:  # on the ground: the phases' collective, the cyclic as last flown (mjheli.control.phases)
                controller.reset()
                command = flown_last.copy()
                command[U_COL] = collective
                command[U_PED] = yaw_balanced_pedal(params, command, state, hub, limits)
                held, estimate = command, controller.estimate
            elif builtin:
                command = controller.command(fed, feedforward)
                held, estimate = controller.saturate(command), controller.estimate
            else:
                command = command_of(controller, row * SAMPLE_TIME, observation)
                held, estimate = np.clip(command, limits[:, 0], limits[:, 1]), np.zeros(0)
            for name, value in (("state", state), ("commanded", command), ("applied", held), ("estimate", estimate),
                                ("measurement", measurement), ("air", air), ("gps_position", reading.gps_position),
                                ("gps_velocity", reading.gps_velocity), ("gyro", reading.gyro), ("accel", reading.accel),
                                ("heading", reading.heading), ("asked", asked), ("target", target), ("servo", flown),
                                ("navigation", navigated), ("navigation_covariance", covariance), ("sensor_errors", carried),
                                ("height_over_ground", over_ground), ("skid_force", sum(c.normal_force for c in skids)),
                                ("ground_effect", 1.0 / ground_effect(params.vector, hub))):
                if value is not None:
                    rows[name].append(np.array(value, dtype=float))
            flown_last = held
            if row == n_rows - 1:
                break
            plant.set_wind(air)
            if servos is None:
                plant.step(held, n=n_steps)
                flown = held
            else:
                for _ in range(n_steps):
                    flown = servos.advance(held, plant.timestep)
                    plant.step(flown, n=1)
    except MjheliError as error:  # what the monitor found before the flight ended, for its record
        error.fault_events = _with_delays(monitor.events, faults)
        raise
    arrays = {name: np.array(values) for name, values in rows.items()}
    mission = Mission(
        air=arrays["air"].reshape(n_rows, WIND_SIZE), gps_position=arrays["gps_position"], gps_velocity=arrays["gps_velocity"],
        gyro=arrays["gyro"], accel=arrays["accel"], heading=arrays["heading"], asked_velocity=arrays["asked"],
        target=arrays["target"], servo=arrays["servo"], waypoints=None if waypoints is None else waypoints.points,
        height_over_ground=arrays["height_over_ground"], skid_force=arrays["skid_force"], contact_points=contact_points,
        contact_forces=contact_forces, ground_effect=arrays["ground_effect"],
        phase=tuple(phase_names) if phases is not None else None, plan=plan,
        navigation=None if sensors.ideal else arrays["navigation"],
        navigation_covariance=None if sensors.ideal else arrays["navigation_covariance"], sensor_errors=arrays["sensor_errors"],
        sensors=sensors.source or ("ideal" if sensors.ideal else "set in Python"), conditions=conditions,
        faults=faults, events=_with_delays(monitor.events, faults),
    )
    return Trajectory(
        time=np.arange(n_rows) * SAMPLE_TIME, state=arrays["state"].reshape(n_rows, N_STATES), commanded=arrays["commanded"],
        applied=arrays["applied"], estimate=arrays["estimate"].reshape(n_rows, -1),
        estimate_names=controller.estimate_names if builtin else (), measurement=arrays["measurement"], plant=plant.name,
        design=controller_name(controller), scenario=scenario, mission=mission,
    )
