"""The navigation filter (mjheli.control.navigation): its propagation is exact where the closed form is
known, a late fix is fused as if it had come at its time, and in a closed-loop flight in wind and
turbulence its covariance describes its errors (NEES).

NEES: at sample k of seed s, e' P^-1 e over the 19 error states whose truth is known (position,
velocity, attitude, the biases, the drifts; e = truth - estimate, the attitude error the local
rotation vector of R^' R_true). Averaged over the N seeds at each sample it is chi-square(19 N) / N if
the filter is consistent. Over the samples after the first second, at least 90 % of these averages
lie in the two-sided 95 % band of that distribution (95 % less a margin: the slow errors, drifts and
biases, keep a flight's samples correlated for tens of seconds), and their mean over samples and
seeds, divided by 19, lies in [0.8, 1.25].

Measured (reference plant, models/r50-flight.toml, 8 m/s wind with its turbulence, servos): rtk, 5
seeds of 10 s (the default run): 100 %, 0.98; rtk, 3 seeds of 60 s: 99.2 %, 1.06; standalone, 3 seeds
of 60 s: 99.2 %, 0.98. With the horizontal accelerometer biases as consider states (their update
dropped, not handed to the tilt): 93.3 %, 0.86; 99.5 %, 0.98; 100 %, 1.05.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from mjheli import trim
from mjheli.conditions.flight_conditions import Conditions, Servos, Turbulence, Wind
from mjheli.conditions.sensors import Reading, Sensors, SensorSpec, sensor_spec
from mjheli.control import navigation
from mjheli.control.controller import SAMPLE_TIME
from mjheli.control.fault_detection import _whitened
from mjheli.control.guidance import Waypoints
from mjheli.control.navigation import N_ERRORS, NavigationFilter, rotation
from mjheli.errors import InputError
from mjheli.flights.fault_replay import RecordedTruth, readings
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.physics.frames import body_to_earth
from mjheli.physics.params import MODEL_DIR, load_params
from mjheli.physics.state import EULER, POSITION, VELOCITY
from mjheli.plants.reference import ReferenceModel

G = 9.81
DT = SAMPLE_TIME


def reading(k: int, accel, gyro=(0.0, 0.0, 0.0), heading=0.0, position=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0),
            fix_time=0.0) -> Reading:
    gyro, accel = np.array(gyro, dtype=float), np.array(accel, dtype=float)
    return Reading(time=k * DT, gyro=gyro, accel=accel, gyro_mean=gyro, accel_mean=accel, heading=heading,
                   gps_position=np.array(position, dtype=float), gps_velocity=np.array(velocity, dtype=float),
                   gps_fix_time=fix_time)


def test_a_level_turn_at_constant_velocity_is_the_closed_form():
    """A level IMU reading gravity alone and a yaw rate of 0.5 rad/s, a compass that agrees, no fixes after
    the first (of velocity (1, 0.5, 0) m/s): p = v t, v constant, psi = 0.5 t, level; the covariance stays
    symmetric positive definite and the position's variance grows without fixes."""
    spec = sensor_spec("rtk")
    navigation = NavigationFilter(spec, G, DT)
    for k in range(51):
        navigation.update(reading(k, (0.0, 0.0, -G), gyro=(0.0, 0.0, 0.5), heading=0.5 * k * DT, velocity=(1.0, 0.5, 0.0)))
    t = 50 * DT
    np.testing.assert_allclose(navigation.position, [t, 0.5 * t, 0.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(navigation.velocity, [1.0, 0.5, 0.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(navigation.euler, [0.0, 0.0, 0.5 * t], rtol=0, atol=1e-12)
    covariance = navigation.covariance
    assert np.array_equal(covariance, covariance.T) and np.linalg.eigvalsh(covariance).min() > 0.0
    assert covariance[0, 0] > spec.gps_horizontal_noise**2 + spec.gps_horizontal_drift**2


def test_a_late_fix_is_fused_as_if_it_had_come_at_its_time():
    """The same fixes (a fix's draws are per fix) delivered at once and 0.1 s late: once the late one has
    arrived the two filters agree to rounding, until the prompt one sees the next fix."""
    prompt = dataclasses.replace(sensor_spec("standalone"), gps_latency=0.0)
    late = dataclasses.replace(prompt, gps_latency=0.1)
    sensors = {spec: Sensors(spec, seed=3) for spec in (prompt, late)}
    filters = {spec: NavigationFilter(prompt, G, DT) for spec in (prompt, late)}
    compared = 0
    for k in range(100):
        t = k * DT
        truth = ([t, 0.5 * t, -10.0], [1.0, 0.5, 0.0], [0.0, 0.0, 0.3], [0.0, 0.0, 0.0], [0.0, 0.0, -G])
        for spec in (prompt, late):
            filters[spec].update(sensors[spec].read(t, *truth))
        if k >= 5 and k % 10 in range(5, 10):  # the 5 Hz fix of 0.2 j s has arrived late, the next not yet at once
            np.testing.assert_allclose(filters[late].nominal, filters[prompt].nominal, rtol=0, atol=1e-12)
            np.testing.assert_allclose(filters[late].covariance, filters[prompt].covariance, rtol=0, atol=1e-15)
            compared += 1
        elif k % 10 in range(1, 5) and k > 10:
            assert not np.allclose(filters[late].nominal, filters[prompt].nominal, rtol=0, atol=1e-9)
    assert compared == 50


def test_update_refuses_a_skipped_sample():
    navigation = NavigationFilter(SensorSpec(gyro_noise=1e-3), G, DT)
    navigation.update(reading(0, (0.0, 0.0, -G)))
    with pytest.raises(InputError, match=r"next sample is t = 0\.02 s"):
        navigation.update(reading(2, (0.0, 0.0, -G)))
    with pytest.raises(InputError, match="SensorSpec"):
        NavigationFilter("rtk", G, DT)


# --- consistency in a closed-loop flight ---------------------------------------------------------

PARAMS = load_params(MODEL_DIR / "r50-flight.toml")
HOVER = trim(PARAMS)


def nees_of(preset: str, seed: int, duration: float) -> np.ndarray:
    """The NEES per sample of a reference-plant hold in 8 m/s wind with its turbulence, with servos."""
    spec = sensor_spec(preset)
    conditions = Conditions(wind=Wind(8.0, 0.0, 0.0), turbulence=Turbulence(seed=seed), servos=Servos())
    flight = fly_mission(ReferenceModel(PARAMS), controller_for("derived", PARAMS, spec), HOVER.state, duration,
                         conditions=conditions, sensors=spec, sensor_seed=seed, waypoints=Waypoints.hold((0.0, 0.0, 0.0)))
    mission, state = flight.mission, flight.state
    nominal, truth = mission.navigation, mission.sensor_errors
    nees = np.empty(len(state))
    for k, row in enumerate(state):
        R_true = np.array(body_to_earth(*row[EULER])).reshape(3, 3)
        turn = rotation(nominal[k, 6:10]).T @ R_true
        angle = np.array([turn[2, 1] - turn[1, 2], turn[0, 2] - turn[2, 0], turn[1, 0] - turn[0, 1]])
        angle *= math.acos(min(1.0, 0.5 * (np.trace(turn) - 1.0))) / max(np.linalg.norm(angle), 1e-300)
        error = np.r_[row[POSITION] - nominal[k, 0:3], R_true @ row[VELOCITY] - nominal[k, 3:6], angle,
                      truth[k, 0:6] - nominal[k, 10:16], truth[k, 6:10] - nominal[k, 16:20]]
        nees[k] = error @ np.linalg.solve(mission.navigation_covariance[k], error)
    return nees


def judge(nees: np.ndarray, n_seeds: int) -> tuple[float, float]:
    """(the share of samples after 1 s whose seed-averaged NEES is in the 95 % band, the mean NEES / 19)."""
    average = nees[:, round(1.0 / DT):].mean(axis=0)
    low, high = stats.chi2.ppf([0.025, 0.975], N_ERRORS * n_seeds) / n_seeds
    return float(np.mean((average >= low) & (average <= high))), float(average.mean() / N_ERRORS)


def test_the_covariance_describes_the_errors_in_short_gusty_holds():
    """The default run's version: rtk, five seeds of 10 s (the module docstring)."""
    share, ratio = judge(np.array([nees_of("rtk", seed, 10.0) for seed in range(1, 6)]), 5)
    assert share >= 0.90 and 0.8 <= ratio <= 1.25, (share, ratio)


def gps_whitened(truth, spec: SensorSpec, seed: int) -> np.ndarray:
    """The whitened innovations of every GPS fix of a filter on the sensors of `seed` reading `truth`, all fused."""
    whitened = []

    def fuse_all(sensor, time, innovation, S):
        if sensor == "gps":
            whitened.append(_whitened(innovation, S))
        return True

    navigation = NavigationFilter(spec, truth.g, DT, gate=fuse_all)
    for reading in readings(truth, spec, seed):
        navigation.update(reading)
    return np.array(whitened)


def test_the_gps_innovations_are_white_over_ten_seconds():
    """The fault monitor's CUSUM needs innovations white over many fixes (mjheli.control.fault_detection). Eight sensor
    seeds replayed over a 60 s hold in 5 m/s wind with turbulence (reference plant, rtk): the whitened GPS innovations'
    means over 10 s (100 fixes, 32 of them per component, after the first 10 s) vary as white noise's, the mean square
    of these means times 100 below the chi-square(32) / 32 quantile that six white components all pass 99.99 % of the
    time (2.39). Measured: 1.01, 1.53, 0.99, 0.94, 0.85, 0.79 (north, east, down, then velocity). Dropping the update
    the horizontal accelerometer biases cannot take, instead of handing it to the tilt, gave 1.34, 5.33, 1.12, 1.05,
    1.45, 0.84."""
    spec = sensor_spec("rtk")
    conditions = Conditions(wind=Wind(5.0, 0.0, 0.0), turbulence=Turbulence(seed=1), servos=Servos())
    flight = fly_mission(ReferenceModel(PARAMS), controller_for("derived", PARAMS, spec), HOVER.state, 60.0,
                         conditions=conditions, sensors=spec, sensor_seed=1, waypoints=Waypoints.hold((0.0, 0.0, 0.0)))
    truth = RecordedTruth(flight, PARAMS.g)
    means = [gps_whitened(truth, spec, seed)[100:500].reshape(4, 100, 6).mean(axis=1) for seed in range(1, 9)]
    ratios = 100.0 * np.mean(np.concatenate(means) ** 2, axis=0)
    limit = stats.chi2.isf(1e-4 / 6, 32) / 32
    assert np.all(ratios < limit), (ratios.round(2), limit)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["rtk", "standalone"])
def test_the_covariance_describes_the_errors_in_a_minute_of_gusty_hold(preset):
    """The module docstring's 60 s figures: three seeds."""
    share, ratio = judge(np.array([nees_of(preset, seed, 60.0) for seed in (1, 2, 3)]), 3)
    assert share >= 0.90 and 0.8 <= ratio <= 1.25, (share, ratio)


def test_at_rest_the_accelerometer_bias_is_learned_along_gravity_only():
    """At rest the velocity tells g tilt + b_a across gravity, never the two apart: over 30 s the filter's
    bias estimate gains nothing across gravity's direction a (under 1 % of the bias's 1-sigma, the share a's
    own estimate moving by its tilt lets through), its variance across a stays the prior grown by the bias
    walk, and it still learns the bias along a, which gravity makes observable (its 1-sigma falls by half at
    least)."""
    spec = sensor_spec("rtk")
    sensors, navigation = Sensors(spec, seed=5), NavigationFilter(spec, G, DT)
    level = np.array(body_to_earth(0.05, -0.03, 0.3)).reshape(3, 3)
    for k in range(round(30.0 / DT) + 1):
        navigation.update(sensors.read(k * DT, [0.0, 0.0, -10.0], [0.0, 0.0, 0.0], [0.05, -0.03, 0.3], [0.0, 0.0, 0.0],
                                       level.T @ np.array([0.0, 0.0, -G])))
    along = rotation(navigation.quaternion)[2]
    bias, covariance = navigation.accel_bias, navigation.covariance[12:15, 12:15]
    assert np.linalg.norm(np.cross(along, bias)) < 0.01 * spec.accel_bias
    across = np.linalg.svd(along[None, :])[2][1:]  # two unit vectors normal to a
    np.testing.assert_allclose(np.diag(across @ covariance @ across.T), spec.accel_bias**2 + spec.accel_bias_walk**2 * 30.0,
                               rtol=1e-4)
    assert math.sqrt(along @ covariance @ along) < 0.5 * spec.accel_bias


def test_the_imu_means_of_a_steady_turn_are_its_rate_and_specific_force():
    """A body turning at 0.4 rad/s about its z axis, level, accelerating at (1, -0.5, 0.2) m/s^2 NED: over one
    sample the mean rate is (0, 0, 0.4) and the mean specific force, in the body axes at the start, is
    R_0' (a - g), to rounding."""
    from mjheli.flights.mission import imu_means

    start, end = np.zeros(19), np.zeros(19)
    start[EULER], end[EULER] = (0.0, 0.0, 0.2), (0.0, 0.0, 0.2 + 0.4 * DT)
    acceleration = np.array([1.0, -0.5, 0.2])
    velocity_start, velocity_end = np.array([2.0, 1.0, 0.0]), np.array([2.0, 1.0, 0.0]) + acceleration * DT
    start[VELOCITY] = np.array(body_to_earth(0.0, 0.0, 0.2)).reshape(3, 3).T @ velocity_start
    end[VELOCITY] = np.array(body_to_earth(0.0, 0.0, 0.2 + 0.4 * DT)).reshape(3, 3).T @ velocity_end
    rates, force = imu_means(start, end, G, DT)
    np.testing.assert_allclose(rates, [0.0, 0.0, 0.4], rtol=0, atol=1e-12)
    turn = np.array(body_to_earth(0.0, 0.0, 0.2)).reshape(3, 3)
    np.testing.assert_allclose(force, turn.T @ (acceleration - [0.0, 0.0, G]), rtol=0, atol=1e-12)


def test_a_scalar_gain_is_lapacks_solve_bit_for_bit():
    """The compass's S is 1 x 1: the filter multiplies by its reciprocal, as np.linalg.solve does (LAPACK's getrs), so
    the filter's floats are those of the solve it replaced, over magnitudes from 1e-12 to 1e4."""
    rng = np.random.default_rng(7)
    for _ in range(2000):
        S = np.array([[abs(rng.standard_normal()) * 10.0 ** rng.integers(-12, 5)]])
        HP = rng.standard_normal((1, N_ERRORS)) * 10.0 ** rng.integers(-12, 5)
        assert np.array_equal(navigation._gain(S, HP), np.linalg.solve(S, HP).T)
    S = np.cov(rng.standard_normal((6, 20))) + np.eye(6)
    HP = rng.standard_normal((6, N_ERRORS))
    assert np.array_equal(navigation._gain(S, HP), np.linalg.solve(S, HP).T)
