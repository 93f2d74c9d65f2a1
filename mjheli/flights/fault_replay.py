"""The sensors, the navigation filter and the fault monitor replayed on a flown trajectory, without the plant.

The fault monitor's false alarms are a property of the filter's innovations on fault-free data; those
depend on the sensors' noise and the motion, not on the loop closed through them. So the false-alarm
rate may be measured on many sensor seeds over one flown trajectory, at the cost of the filter alone
(the plant, the controller and the gusts cost three quarters of a flight: scripts/faults.py). The
replayed sensors read the recorded truth: the IMU's means over each sample from the states at its
ends (`mjheli.flights.mission.imu_means`), and the mean specific force as its instant too (a flight's
instant is the rotor's force at the sample; the filter steps on the means, and reads the instant only
for its first attitude). Faults of the compass and the GPS may be injected; an IMU axis without data
needs the loop's substitutes (`mjheli.flights.mission`), so IMU faults are flown, not replayed.
"""

from __future__ import annotations

import numpy as np

from mjheli.conditions.sensor_faults import FaultInjector
from mjheli.conditions.sensors import Sensors, SensorSpec
from mjheli.control.controller import SAMPLE_TIME
from mjheli.control.fault_detection import FaultMonitor
from mjheli.control.navigation import NavigationFilter
from mjheli.errors import InputError
from mjheli.flights.mission import imu_means
from mjheli.flights.trajectory import Trajectory
from mjheli.physics.frames import body_to_earth, rotate
from mjheli.physics.state import EULER, POSITION, RATES, VELOCITY


class RecordedTruth:
    """What the sensors of a flight read, per sample, computed once for many replays."""

    def __init__(self, flight: Trajectory, g: float):
        states = np.asarray(flight.state, dtype=float)
        self.g = float(g)
        self.time = np.asarray(flight.time, dtype=float)
        self.position, self.euler, self.rates = states[:, POSITION], states[:, EULER], states[:, RATES]
        self.velocity = np.array([rotate(body_to_earth(*map(float, s[EULER])), *map(float, s[VELOCITY])) for s in states])
        means = [imu_means(states[k - 1], states[k], g, SAMPLE_TIME) for k in range(1, len(states))]
        self.mean_rates = np.array([self.rates[0], *(m[0] for m in means)])
        # the first sample has no interval before it: its specific force is the one over the first interval
        self.mean_force = np.array([means[0][1], *(m[1] for m in means)])


def readings(truth: RecordedTruth, spec: SensorSpec, seed: int):
    """The sensors of `seed` reading `truth`, a `Reading` per sample."""
    reader = Sensors(spec, seed=seed, dt=SAMPLE_TIME)
    for k in range(len(truth.time)):
        yield reader.read(k * SAMPLE_TIME, truth.position[k], truth.velocity[k], truth.euler[k], truth.rates[k], truth.mean_force[k],
                          truth.mean_rates[k], truth.mean_force[k])


def replay(truth: RecordedTruth, spec: SensorSpec, seed: int, faults=(), accommodate: bool = False) -> FaultMonitor:
    """The monitor after the sensors of `seed` and the filter have read the whole of `truth` (events, NIS)."""
    if any(fault.channel.startswith(("gyro", "accel")) for fault in faults):
        raise InputError("IMU faults need the loop's substitutes for the axis: fly them (mjheli.flights.mission.fly_mission)")
    injector = FaultInjector(faults, spec, seed, SAMPLE_TIME)
    monitor = FaultMonitor(spec, SAMPLE_TIME, accommodate=accommodate)
    navigation = NavigationFilter(spec, truth.g, SAMPLE_TIME, gate=monitor.gate)
    for reading in readings(truth, spec, seed):
        reading = injector.apply(reading)
        monitor.check(reading)
        navigation.update(reading)
    return monitor
