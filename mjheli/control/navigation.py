"""The navigation filter: position, velocity and attitude from the IMU, the compass and the GPS.

An error-state (multiplicative) extended Kalman filter after J. Sola, "Quaternion kinematics for
the error-state Kalman filter", arXiv:1711.02508, 2017 (cited as Sola and its section or equation).
The nominal state is NED position p, NED velocity v, the attitude quaternion q (body FRD to NED,
Hamilton, scalar first), the gyro and accelerometer biases b_g, b_a, and the slow errors of the
sensors (`mjheli.conditions.sensors`): the GPS position's Gauss-Markov drift d (NED) and the
compass's d_c. The error state is dx = (dp, dv, dtheta, db_g, db_a, dd, dd_c), 19 numbers, the true
value less the nominal one, with the attitude error local: q_true = q (x) q{dtheta} (Sola 5.3, eq. 235c
and table 3, the "local" column). Its covariance P.

Each controller sample k (`update`):

1. propagate from k - 1 to k (Sola 5.4.1 and 5.4.3, eqs. 260 and 270) on the reading of sample k. The
   IMU integrates (`Reading.gyro_mean`, `Reading.accel_mean`, `mjheli.flights.mission.imu_means`): the mean
   rate and specific force over the interval that ends at k, in the body axes at the interval's start (its
   delta-angle and delta-velocity over dt), so the attitude and velocity steps are exact and only the position's
   second-order term approximates. The process noise is Sola's (eq. 262 and 271) from the sensor file:
   the white densities N as variances N^2 dt of a velocity and an angle increment (the force's turned
   from the body frame, R N R' dt), the bias walks K^2 dt, and each drift sigma^2 (1 - a^2) with
   a = exp(-dt/tau), the exact discretisation the sensors fly;
2. fuse the compass, psi(q) + d_c + white noise, at every sample, and
3. when the reading brings a new GPS fix, fuse it at the time it describes (`Reading.gps_fix_time`,
   gps_latency ago): the filter keeps the states, covariances and readings of the samples since the
   last fix, goes back to the fix's sample, fuses position p + d and velocity v there, and flies the
   samples since again (propagation and compass) to now.

Each fusion is Sola 6.1 (eqs. 274-276, the covariance in Joseph form, eq. 276's remark), the error
injected into the nominal state (6.2, eq. 282) and the error's covariance reset (6.3, eqs. 284-287).
A `gate` (`mjheli.control.fault_detection.FaultMonitor.gate`) sees each new compass sample's and each fix's
innovation and its covariance S = H P H' + R before they are fused and may refuse them (a sensor found faulty);
a compass that reads NaN (no data, `mjheli.conditions.sensor_faults`) is never fused. A sample flown again
after a late fix keeps the decision taken when it came.
A figure of zero in the sensor file is floored: white measurement noises at `MEASUREMENT_FLOOR` of their
unit (the update would divide by zero), a 1-sigma of zero starts that error at exactly zero.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

from mjheli.conditions.sensors import Reading, SensorSpec
from mjheli.errors import InputError
from mjheli.physics.frames import euler_to_quaternion, quaternion_to_euler

N_ERRORS = 19
P, V, THETA, BIAS_GYRO, BIAS_ACCEL, DRIFT_GPS = (slice(3 * i, 3 * i + 3) for i in range(6))
DRIFT_COMPASS = 18
NAVIGATION_NAMES = ("p_n", "p_e", "p_d", "v_n", "v_e", "v_d", "q_w", "q_x", "q_y", "q_z", "b_gx", "b_gy", "b_gz",
                    "b_ax", "b_ay", "b_az", "d_n", "d_e", "d_d", "d_compass")  # the nominal state
ERROR_NAMES = ("dp_n", "dp_e", "dp_d", "dv_n", "dv_e", "dv_d", "dtheta_x", "dtheta_y", "dtheta_z",
               "db_gx", "db_gy", "db_gz", "db_ax", "db_ay", "db_az", "dd_n", "dd_e", "dd_d", "dd_compass")
TILT_X, TILT_Y, HEADING = (ERROR_NAMES.index(name) for name in ("dtheta_x", "dtheta_y", "dtheta_z"))
BIAS_X, BIAS_Y = ERROR_NAMES.index("db_ax"), ERROR_NAMES.index("db_ay")
# Near hover the velocity tells g tilt + b_a across gravity, never the two apart, and a first-order filter
# that updated both would walk along that line as its linearisation point moves, growing sure of what it
# cannot know (docs/model.md section 16). So, as ArduPilot's EKF3 inhibits learning accelerometer biases on
# axes away from the vertical, the bias's part across gravity is never updated: a fusion hands what it
# would have moved it by to the tilt that moves the velocity alike (`_fuse`), so that the combination the
# velocity tells gets the whole of its update and the innovations stay white. Its uncertainty and its
# correlations stay in the covariance, as a consider state's (S. F. Schmidt, "Application of state-space
# methods to navigation problems", Advances in Control Systems 3, 1966).
# The first reading's specific force is taken as gravity's alone (roll and pitch from it), but the flight
# may start accelerated: a hover trimmed for still air and started in an 8 m/s wind accelerates at about
# 1 m/s^2 (docs/model.md section 16). The tilt's initial 1-sigma counts an unknown horizontal acceleration
# of this size per axis.
INITIAL_ACCELERATION = 2.0  # m/s^2
MEASUREMENT_FLOOR = 1e-6  # a white measurement noise of zero in the sensor file counts as this (m, m/s, rad)
RESET = "reset"  # a gate's answer: take the fix's position as it is (`NavigationFilter._reset_to_fix`)
_IDENTITY = np.eye(N_ERRORS)
_IDENTITY.flags.writeable = False


def skew(vector: np.ndarray) -> np.ndarray:
    """[v]_x, the cross-product matrix (Sola eq. 9)."""
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotation(q: np.ndarray) -> np.ndarray:
    """R{q} (Sola eq. 115): body to NED."""
    w, x, y, z = q
    return np.array([
        [w * w + x * x - y * y - z * z, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), w * w - x * x + y * y - z * z, 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ])


def quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a (x) b, Hamilton (Sola eq. 12)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def _norm(vector: np.ndarray) -> float:
    """|v|, as np.linalg.norm computes it (sqrt of v . v), without its overhead."""
    return math.sqrt(vector.dot(vector))


def rotation_quaternion(angle: np.ndarray) -> np.ndarray:
    """q{theta} = Exp(theta), the rotation by the vector theta (Sola eq. 101)."""
    norm = _norm(angle)
    quaternion = np.empty(4)
    if norm < 1e-12:
        quaternion[0], quaternion[1:] = 1.0, 0.5 * angle
        return quaternion / math.sqrt(1.0 + 0.25 * norm * norm)
    quaternion[0], quaternion[1:] = math.cos(0.5 * norm), math.sin(0.5 * norm) / norm * angle
    return quaternion


def rotation_matrix(angle: np.ndarray) -> np.ndarray:
    """R{theta} = Exp([theta]_x), Rodrigues (Sola eq. 77)."""
    return rotation(rotation_quaternion(angle))


def _markov_step(sigma: float, tau: float, dt: float) -> tuple[float, float]:
    """(a, variance of the increment) of a Gauss-Markov process over dt: a = exp(-dt/tau), sigma^2 (1 - a^2); none without tau."""
    if tau == 0.0:
        return 0.0, 0.0
    return math.exp(-dt / tau), -(sigma**2) * math.expm1(-2.0 * dt / tau)


def innovation_covariance(covariance: np.ndarray, H: np.ndarray, noise: np.ndarray) -> np.ndarray:
    """S = H P H' + R (Sola eq. 274's denominator)."""
    return H @ covariance @ H.T + noise


def _gain(S: np.ndarray, HP: np.ndarray) -> np.ndarray:
    """K = (S^-1 H P)' (Sola eq. 274). For a scalar S, H P times 1 / S: LAPACK's solve (getrs) multiplies by the
    pivot's reciprocal too, so these are the solve's floats, at a fraction of its cost (tests/test_navigation.py)."""
    if S.shape == (1, 1):
        return (HP * (1.0 / S[0, 0])).T
    return np.linalg.solve(S, HP).T


def _floored(sigma: float) -> float:
    """The variance of a white measurement noise, at least `MEASUREMENT_FLOOR` squared."""
    return max(sigma, MEASUREMENT_FLOOR) ** 2


@dataclasses.dataclass
class _Sample:
    """What the filter keeps of one sample, to fly it again after a late fix."""

    index: int
    reading: Reading
    nominal: np.ndarray  # p, v, q, b_g, b_a, d, d_c (20)
    covariance: np.ndarray  # (19, 19)
    compass_fused: bool = True  # whether its compass reading was fused


class NavigationFilter:
    """The error-state Kalman filter of one flight: `update` it with every sample's `Reading` from t = 0 (a new
    flight needs a new filter).

    After an update, `position`, `velocity` (NED), `quaternion`, `euler`, `gyro_bias`, `accel_bias`,
    `gps_drift`, `compass_drift` are the estimates at the reading's time and `covariance` the error
    state's (`ERROR_NAMES`); `rates` is the last gyro reading less the bias estimate.

    `gate(sensor, time, innovation, S)`, if given, is asked before each fusion of a new compass sample
    (sensor "compass") and of a new fix ("gps", its innovation position then velocity) at the reading's
    time, and fuses it only if it answers True; for a fix it may answer `RESET`: the position is then the
    fix's, its error the fix's noise, as a filter that has lost its position starts again."""

    def __init__(self, spec: SensorSpec, g: float, dt: float, gate=None):
        if not isinstance(spec, SensorSpec):
            raise InputError(f"spec must be a SensorSpec (see mjheli.conditions.sensors.sensor_spec), got {type(spec).__name__}")
        self.spec, self.g, self.dt = spec, float(g), float(dt)
        self.gate = gate
        self._gravity = np.array([0.0, 0.0, self.g])
        self._a_gps, q_h = _markov_step(spec.gps_horizontal_drift, spec.gps_drift_time, self.dt)
        q_v = _markov_step(spec.gps_vertical_drift, spec.gps_drift_time, self.dt)[1]
        self._a_compass, q_c = _markov_step(spec.compass_drift, spec.compass_drift_time, self.dt)
        q = np.zeros(N_ERRORS)  # Sola eq. 262 per axis: V_i, Theta_i, A_i, Omega_i, and the drifts' increments
        self._force_noise = np.eye(3) * spec.accel_noise**2 * self.dt  # body frame, turned in _propagate
        q[THETA] = spec.gyro_noise**2 * self.dt
        q[BIAS_GYRO] = spec.gyro_bias_walk**2 * self.dt
        q[BIAS_ACCEL] = spec.accel_bias_walk**2 * self.dt
        q[DRIFT_GPS] = (q_h, q_h, q_v)
        q[DRIFT_COMPASS] = q_c
        self._process_noise = np.diag(q)
        self._least_vertical_bias_variance = 2.0 * (spec.accel_bias**2 / self.g) ** 2  # `_propagate`
        self._compass_variance = _floored(spec.compass_noise)
        self._gps_variance = np.diag([_floored(spec.gps_horizontal_noise)] * 2 + [_floored(spec.gps_vertical_noise)]
                                     + [_floored(spec.gps_velocity_noise)] * 3)
        self._samples: collections.deque[_Sample] = collections.deque()  # from the last fix's sample to now
        self._fix_time: float | None = None
        self._refused_velocity_sum, self._refused_count = np.zeros(3), 0  # the fixes refused since the last one fused
        # the constant parts of the transition (Sola eq. 269), the fix's H, the identity of eqs. 276 and 287
        self._transition = np.eye(N_ERRORS)
        self._transition[P, V] = np.eye(3) * self.dt
        self._transition[THETA, BIAS_GYRO] = -np.eye(3) * self.dt
        self._transition[DRIFT_GPS, DRIFT_GPS] = np.eye(3) * self._a_gps
        self._transition[DRIFT_COMPASS, DRIFT_COMPASS] = self._a_compass
        self._fix_H = np.zeros((6, N_ERRORS))
        self._fix_H[0:3, P] = self._fix_H[0:3, DRIFT_GPS] = np.eye(3)
        self._fix_H[3:6, V] = np.eye(3)
        self._fix_H.flags.writeable = self._transition.flags.writeable = False  # copied where a sample changes them

    # --- the estimates ---
    @property
    def nominal(self) -> np.ndarray:
        """p, v, q (w, x, y, z), b_g, b_a, d, d_c: the 20 numbers of the nominal state."""
        return self._samples[-1].nominal.copy()

    @property
    def covariance(self) -> np.ndarray:
        return self._samples[-1].covariance.copy()

    position = property(lambda self: self.nominal[0:3])
    velocity = property(lambda self: self.nominal[3:6])
    quaternion = property(lambda self: self.nominal[6:10])
    gyro_bias = property(lambda self: self.nominal[10:13])
    accel_bias = property(lambda self: self.nominal[13:16])
    gps_drift = property(lambda self: self.nominal[16:19])
    compass_drift = property(lambda self: float(self.nominal[19]))

    @property
    def euler(self) -> tuple[float, float, float]:
        return quaternion_to_euler(*map(float, self.quaternion))

    @property
    def rates(self) -> np.ndarray:
        """The newest gyro sample less the bias estimate (body FRD, rad/s): the rates now, for the rate loop."""
        return self._samples[-1].reading.gyro - self.gyro_bias

    def velocity_body(self) -> np.ndarray:
        """The NED velocity estimate turned into the body frame by the attitude estimate."""
        return rotation(self.quaternion).T @ self.velocity

    # --- one sample ---
    def update(self, reading: Reading) -> None:
        """Take the reading of the next sample: propagate to it, fuse its compass and, if it brings one, its new fix."""
        if not self._samples:
            self._start(reading)
            return
        last = self._samples[-1]
        index = last.index + 1
        if abs(reading.time - index * self.dt) > 1e-9:
            raise InputError(f"navigation updated at t = {reading.time!r} s, but the next sample is t = {index * self.dt:.6g} s: "
                             "update it with every sample's reading, and make a new filter for a new flight")
        self._samples.append(self._flown(last, index, reading, None))
        if abs(reading.gps_fix_time - self._fix_time) > 1e-9:
            self._fuse_fix(reading)

    def _start(self, reading: Reading) -> None:
        """The first state from the first reading (Sola 7.x leaves it to the user): position and velocity from
        the fix, roll and pitch from the specific force as if unaccelerated (`INITIAL_ACCELERATION`), heading from the compass; its
        covariance from the sensor file's 1-sigma figures, with the correlations these choices make (the
        position's error is the drift's, the tilt's the accelerometer bias's, the heading's the compass drift's)."""
        spec, g = self.spec, self.g
        f_x, f_y, f_z = map(float, reading.accel)
        phi, theta = math.atan2(-f_y, -f_z), math.atan2(f_x, math.hypot(f_y, f_z))
        nominal = np.zeros(20)
        nominal[0:3], nominal[3:6] = reading.gps_position, reading.gps_velocity
        nominal[6:10] = euler_to_quaternion(phi, theta, float(reading.heading))
        covariance = np.zeros((N_ERRORS, N_ERRORS))
        drift = np.array([spec.gps_horizontal_drift] * 2 + [spec.gps_vertical_drift]) ** 2
        white = np.array([spec.gps_horizontal_noise] * 2 + [spec.gps_vertical_noise]) ** 2
        covariance[P, P] = np.diag(drift + white)
        covariance[P, DRIFT_GPS] = covariance[DRIFT_GPS, P] = -np.diag(drift)  # p_true - p^ = -(d + w), d_true - d^ = d
        covariance[DRIFT_GPS, DRIFT_GPS] = np.diag(drift)
        covariance[V, V] = np.eye(3) * spec.gps_velocity_noise**2
        tilt = (spec.accel_bias**2 + spec.accel_noise**2 / self.dt + INITIAL_ACCELERATION**2) / g**2
        covariance[TILT_X, TILT_X] = covariance[TILT_Y, TILT_Y] = tilt
        # near level roll^ = roll - b_y/g and pitch^ = pitch + b_x/g: dtheta_x = b_y/g, dtheta_y = -b_x/g, db_a = b_a
        covariance[TILT_X, BIAS_Y] = covariance[BIAS_Y, TILT_X] = spec.accel_bias**2 / g
        covariance[TILT_Y, BIAS_X] = covariance[BIAS_X, TILT_Y] = -spec.accel_bias**2 / g
        covariance[HEADING, HEADING] = spec.compass_noise**2 + spec.compass_drift**2
        covariance[HEADING, DRIFT_COMPASS] = covariance[DRIFT_COMPASS, HEADING] = -spec.compass_drift**2
        covariance[DRIFT_COMPASS, DRIFT_COMPASS] = spec.compass_drift**2
        covariance[BIAS_GYRO, BIAS_GYRO] = np.eye(3) * spec.gyro_bias**2
        covariance[BIAS_ACCEL, BIAS_ACCEL] = np.eye(3) * spec.accel_bias**2
        self._samples.append(_Sample(0, reading, nominal, covariance))
        self._fix_time = float(reading.gps_fix_time)

    def _flown(self, previous: _Sample, index: int, reading: Reading, fused: bool | None) -> _Sample:
        """The sample `index` from the one before: propagated on its reading, then the compass fused if `fused`
        (None: a new sample, whose compass is fused if it has data and the gate lets it)."""
        nominal, covariance = self._propagate(previous.nominal, previous.covariance, reading)
        heading = float(reading.heading)
        new = fused is None
        if new:
            fused = not math.isnan(heading)
        if fused:
            H, innovation = self._compass_innovation(nominal, heading)
            noise = np.array([[self._compass_variance]])
            S = innovation_covariance(covariance, H, noise)
            if new and self.gate is not None:
                fused = bool(self.gate("compass", reading.time, innovation, S))
            if fused:
                nominal, covariance = self._fuse(nominal, covariance, H, innovation, noise, S)
        return _Sample(index, reading, nominal, covariance, fused)

    def _propagate(self, nominal: np.ndarray, covariance: np.ndarray, reading: Reading):
        """Sola eq. 260 (nominal) and 269-270 (error covariance, P <- F_x P F_x' + Q_i) over one sample."""
        dt = self.dt
        p, v, q = nominal[0:3], nominal[3:6], nominal[6:10]
        b_g, b_a = nominal[10:13], nominal[13:16]
        rate = reading.gyro_mean - b_g  # the interval's mean, in the body axes at its start
        force = reading.accel_mean - b_a
        R = rotation(q)
        acceleration = R @ force + self._gravity
        following = nominal.copy()
        following[0:3] = p + v * dt + 0.5 * acceleration * dt * dt
        following[3:6] = v + acceleration * dt
        turned = quaternion_product(q, rotation_quaternion(rate * dt))
        following[6:10] = turned / _norm(turned)
        following[16:19] = self._a_gps * nominal[16:19]
        following[19] = self._a_compass * nominal[19]
        F = self._transition.copy()
        F[V, THETA] = -R @ skew(force) * dt
        F[V, BIAS_ACCEL] = -R * dt
        F[THETA, THETA] = rotation_matrix(rate * dt).T
        noise = self._process_noise.copy()
        noise[V, V] = R @ self._force_noise @ R.T
        covariance = F @ covariance @ F.T + noise
        # In hover the tilt and the horizontal accelerometer bias are one unknown: what the velocity
        # tells is g tilt + b_a, so their errors stay as large as the bias's prior sigma_b (over g)
        # along that line. The bias's component along gravity then has an error a first-order filter
        # cannot see, -|horizontal bias error|^2 / (2 g) (the specific force keeps its length g), of
        # second moment 2 (sigma_b^2 / g)^2: the filter never claims to know it better.
        along = R.T[:, 2]  # gravity's direction in the body axes
        deficit = self._least_vertical_bias_variance - along @ covariance[BIAS_ACCEL, BIAS_ACCEL] @ along
        if deficit > 0.0:
            covariance[BIAS_ACCEL, BIAS_ACCEL] += deficit * np.outer(along, along)
        return following, covariance

    @staticmethod
    def _compass_innovation(nominal: np.ndarray, heading: float) -> tuple[np.ndarray, np.ndarray]:
        """(H, innovation) of the compass: it reads psi(q) + d_c + white noise; H from d psi / d dtheta with R_true = R (I + [dtheta]_x)."""
        R = rotation(nominal[6:10])
        psi = math.atan2(R[1, 0], R[0, 0])
        H = np.zeros((1, N_ERRORS))
        scale = 1.0 / (R[0, 0] ** 2 + R[1, 0] ** 2)  # d atan2(R10, R00) with dR = R [dtheta]_x, column 0
        H[0, TILT_Y] = scale * (R[1, 0] * R[0, 2] - R[0, 0] * R[1, 2])
        H[0, HEADING] = scale * (R[0, 0] * R[1, 1] - R[1, 0] * R[0, 1])
        H[0, DRIFT_COMPASS] = 1.0
        return H, np.array([math.remainder(heading - psi - nominal[19], 2.0 * math.pi)])

    def _fuse_fix(self, reading: Reading) -> None:
        """The delayed update: fuse the fix at the sample it describes and fly the samples since again."""
        fix_index = round(reading.gps_fix_time / self.dt)
        while self._samples[0].index < fix_index:
            self._samples.popleft()  # later fixes describe later samples
        first = self._samples[0]
        if first.index != fix_index:
            raise InputError(f"a GPS fix of t = {reading.gps_fix_time:g} s describes no sample the filter has kept")
        H = self._fix_H
        nominal = first.nominal
        innovation = np.r_[reading.gps_position - nominal[0:3] - nominal[16:19], reading.gps_velocity - nominal[3:6]]
        self._fix_time = float(reading.gps_fix_time)
        S = innovation_covariance(first.covariance, H, self._gps_variance)
        decision = True if self.gate is None else self.gate("gps", reading.time, innovation, S)
        if not decision:
            self._refused_velocity_sum += innovation[3:6]
            self._refused_count += 1
            return
        if decision is RESET:
            mean = (self._refused_velocity_sum + innovation[3:6]) / (self._refused_count + 1)
            first.nominal, first.covariance = self._reset_to_fix(nominal, first.covariance, reading, mean)
        else:
            first.nominal, first.covariance = self._fuse(nominal, first.covariance, H, innovation, self._gps_variance, S)
        self._refused_velocity_sum, self._refused_count = np.zeros(3), 0
        for i in range(1, len(self._samples)):
            self._samples[i] = self._flown(self._samples[i - 1], self._samples[i].index, self._samples[i].reading,
                                           self._samples[i].compass_fused)

    def _reset_to_fix(self, nominal: np.ndarray, covariance: np.ndarray, reading: Reading, velocity_disagreement: np.ndarray):
        """The position taken from the fix (less the drift estimate), its covariance the fix's noise, as ArduPilot's EKF
        resets its position to the GPS. The velocity stays the filter's, a faulty receiver's may be anything, but its
        variance grows to at least the square of `velocity_disagreement`, the mean velocity innovation of the fixes refused
        since the last one fused and this one, so that the next fixes can correct a dead-reckoned velocity; a mean, since
        one fix of a noisy receiver would have its noise taken for the velocity's error (docs/model.md 22.3). Both
        uncorrelated with the rest."""
        reset = nominal.copy()
        reset[0:3] = reading.gps_position - nominal[16:19]
        disagreement = np.maximum(np.diag(covariance)[V], velocity_disagreement**2)
        covariance = covariance.copy()
        for block in (P, V):
            covariance[block, :] = 0.0
            covariance[:, block] = 0.0
        covariance[P, P] = self._gps_variance[0:3, 0:3]
        covariance[V, V] = np.diag(disagreement)
        return reset, covariance

    def _fuse(self, nominal: np.ndarray, covariance: np.ndarray, H: np.ndarray, innovation: np.ndarray, noise: np.ndarray,
              S: np.ndarray):
        """Sola eqs. 274-276 (Joseph form, which holds for any gain), 282 (injection) and 284-287 (reset), S = H P H' + R.
        The accelerometer bias is updated only along gravity's direction a in the body: the rest of its update db
        goes to the tilt a x db / g, whose acceleration error g a x dtheta the velocity cannot tell from db's."""
        K = _gain(S, H @ covariance)
        along = rotation(nominal[6:10])[2, :]  # a = R' e_z
        bias_gain = K[BIAS_ACCEL].copy()
        K[THETA] += skew(along) @ bias_gain / self.g
        K[BIAS_ACCEL] = np.outer(along, along) @ bias_gain
        error = K @ innovation
        A = _IDENTITY - K @ H
        covariance = A @ covariance @ A.T + K @ noise @ K.T
        injected = nominal.copy()
        injected[0:6] += error[0:6]
        turned = quaternion_product(nominal[6:10], rotation_quaternion(error[THETA]))
        injected[6:10] = turned / _norm(turned)
        injected[10:19] += error[9:18]
        injected[19] += error[DRIFT_COMPASS]
        G = _IDENTITY.copy()
        G[THETA, THETA] -= skew(0.5 * error[THETA])
        covariance = G @ covariance @ G.T
        return injected, 0.5 * (covariance + covariance.T)
