"""Rate gyros, accelerometers, a compass and a GPS: what the controller reads instead of the truth.

The report lists these sensors and assumes them ideal (its controller measures u, v, w, p, q, r
and psi exactly). `Sensors` corrupts the true values it is given once per controller sample with
the errors of a `SensorSpec`; the `ideal` preset returns the truth itself, bit for bit.

Conventions, per axis and independent between axes (the IMU noise model of Kalibr,
github.com/ethz-asl/kalibr/wiki/IMU-Noise-Model):

- white noise of density N [unit/sqrt(Hz)] sampled every dt has the standard deviation
  N / sqrt(dt) per sample (the sensor's filter band-limits it to the Nyquist frequency 1/(2 dt));
- a bias b starts at b_0 ~ normal(0, bias^2), drawn once per flight, and walks: with density
  K [unit/s/sqrt(Hz)], b(k+1) = b(k) + K sqrt(dt) w(k), w(k) ~ normal(0, 1), so that
  var(b(t) - b_0) = K^2 t; a reading at t = k dt carries b(k);
- rate gyro (body FRD, rad/s): p, q, r + bias + white noise;
- accelerometer (body FRD, m/s^2): the specific force (acceleration minus gravity) + bias +
  white noise;
- a slow error ("drift") is a first-order Gauss-Markov process of standard deviation sigma and
  correlation time tau, started from its stationary distribution, x(0) ~ normal(0, sigma^2), and
  discretised exactly: x(k+1) = a x(k) + sigma sqrt(1 - a^2) n(k), a = exp(-dt/tau), n(k) ~
  normal(0, 1), so that var x = sigma^2 and corr(x(t), x(t + s)) = exp(-|s|/tau) at every sample;
  a reading at t = k dt carries x(k);
- compass: psi + its drift (`compass_drift`, `compass_drift_time`) + white noise of standard
  deviation `compass_noise` per sample, wrapped to (-pi, pi]; a compass without either returns
  psi as given (unwrapped, as the controller reads it today, and it wraps the heading error itself);
- GPS (NED position and velocity): fixes are taken at the true times k / gps_rate (with
  gps_rate = inf at every sample) and delivered gps_latency later; a read at t returns the newest
  fix delivered by t and holds it until the next. A fix describes the newest controller sample at
  or before its time (the samples are the only truth there is) and `gps_fix_time` is that
  sample's time. Before the first delivery (t < gps_latency) the fix of t = 0 is returned: the
  receiver is taken to have been tracking before the flight began, and the start state stands in
  for the unknown truth before t = 0. A fix's position carries the receiver's drift at that
  sample (a Gauss-Markov process per axis, advanced every sample: north and east with
  `gps_horizontal_drift`, down with `gps_vertical_drift`, all with `gps_drift_time`) and its own
  white noise: north and east with `gps_horizontal_noise`, down with `gps_vertical_noise`; each
  velocity axis carries white noise of `gps_velocity_noise` (standard deviations per fix).

"At or before" and "delivered by" allow 1e-9 s for floating-point time. Each sensor draws from
its own random stream of the seed, the same numbers whatever its noise and bias figures, so two
specifications flown with one seed see the same normalised noise (common random numbers; the
GPS's white draws are per fix, so its rate and latency change them; the drifts have streams of
their own, drawn every sample), and a figure of zero adds nothing.

A file holds a ``[sensors]`` section of ``name = [value, "unit"]`` entries, units as
`SENSOR_UNITS`; the presets are `PRESETS` (models/sensors/).
"""

from __future__ import annotations

import collections
import dataclasses
import math
from pathlib import Path

import numpy as np

from mjheli.errors import InputError, ParameterError
from mjheli.physics.params import MODEL_DIR, entry_value, read_toml
from mjheli.physics.state import checked_vector

# Every field of `SensorSpec` with the unit its file entry must state.
SENSOR_UNITS: dict[str, str] = {
    "gyro_noise": "rad/s/sqrt(Hz)",
    "gyro_bias": "rad/s",
    "gyro_bias_walk": "rad/s^2/sqrt(Hz)",
    "accel_noise": "m/s^2/sqrt(Hz)",
    "accel_bias": "m/s^2",
    "accel_bias_walk": "m/s^3/sqrt(Hz)",
    "compass_noise": "rad",
    "compass_drift": "rad",
    "compass_drift_time": "s",
    "gps_rate": "Hz",
    "gps_latency": "s",
    "gps_horizontal_noise": "m",
    "gps_vertical_noise": "m",
    "gps_velocity_noise": "m/s",
    "gps_horizontal_drift": "m",
    "gps_vertical_drift": "m",
    "gps_drift_time": "s",
}
# Each drift's standard deviations and the field of its correlation time.
_DRIFTS = {"compass_drift_time": ("compass_drift",), "gps_drift_time": ("gps_horizontal_drift", "gps_vertical_drift")}
PRESETS: dict[str, Path] = {name: MODEL_DIR / "sensors" / f"{name}.toml" for name in ("ideal", "rtk", "standalone")}
_TIME_TOLERANCE = 1e-9  # s


@dataclasses.dataclass(frozen=True)
class SensorSpec:
    """The error figures of the sensors (see the module docstring for what each means); all zero
    and a GPS fix at every sample without latency is the ideal sensor set."""

    gyro_noise: float = 0.0  # rad/s/sqrt(Hz), white-noise density
    gyro_bias: float = 0.0  # rad/s, 1-sigma of the bias drawn at the start of a flight
    gyro_bias_walk: float = 0.0  # rad/s^2/sqrt(Hz), bias random walk
    accel_noise: float = 0.0  # m/s^2/sqrt(Hz)
    accel_bias: float = 0.0  # m/s^2
    accel_bias_walk: float = 0.0  # m/s^3/sqrt(Hz)
    compass_noise: float = 0.0  # rad, 1-sigma per sample
    compass_drift: float = 0.0  # rad, 1-sigma of the slow (Gauss-Markov) heading error
    compass_drift_time: float = 0.0  # s, its correlation time
    gps_rate: float = math.inf  # Hz; inf: a fix every sample
    gps_latency: float = 0.0  # s from a fix's time to its delivery
    gps_horizontal_noise: float = 0.0  # m, 1-sigma per fix, north and east each
    gps_vertical_noise: float = 0.0  # m, 1-sigma per fix, down
    gps_velocity_noise: float = 0.0  # m/s, 1-sigma per fix, each axis
    gps_horizontal_drift: float = 0.0  # m, 1-sigma of the slow (Gauss-Markov) position error, north and east each
    gps_vertical_drift: float = 0.0  # m, down
    gps_drift_time: float = 0.0  # s, its correlation time
    source: str = dataclasses.field(default="", compare=False)  # the file it came from

    def __post_init__(self) -> None:
        for name in SENSOR_UNITS:
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ParameterError(f"field '{name}' must be a number in {SENSOR_UNITS[name]}, got {value!r}")
            value = float(value)
            if math.isnan(value) or (math.isinf(value) and name != "gps_rate"):
                raise ParameterError(f"field '{name}' must be a finite number, got {value}")
            if value < 0.0:
                raise ParameterError(f"field '{name}' must not be negative, got {value}: give the size of the error")
            object.__setattr__(self, name, value)
        if self.gps_rate <= 0.0:
            raise ParameterError(f"field 'gps_rate' must be positive (inf for a fix every sample), got {self.gps_rate}")
        for time, sigmas in _DRIFTS.items():
            drifting = [name for name in sigmas if getattr(self, name) > 0.0]
            if drifting and getattr(self, time) == 0.0:
                raise ParameterError(f"field '{time}' must be positive with {' and '.join(drifting)}: give the correlation time "
                                     "of the drift")

    @property
    def ideal(self) -> bool:
        """Whether the readings are the truth: no noise, bias or walk, a GPS fix every sample, no latency."""
        return self == SensorSpec()

    def measurement_variance(self, dt: float = 0.02) -> dict[str, float]:
        """The variance of one sample of each measured quantity: 'gyro', 'accel', 'compass', 'gps_position_h',
        'gps_position_v', 'gps_velocity' (white parts only), for designing a Kalman filter."""
        dt = _sample_time(dt)
        return {
            "gyro": self.gyro_noise**2 / dt,  # (rad/s)^2
            "accel": self.accel_noise**2 / dt,  # (m/s^2)^2
            "compass": self.compass_noise**2,  # rad^2
            "gps_position_h": self.gps_horizontal_noise**2,  # m^2, north and east each
            "gps_position_v": self.gps_vertical_noise**2,  # m^2
            "gps_velocity": self.gps_velocity_noise**2,  # (m/s)^2, each axis
        }


def load_sensors(path: str | Path) -> SensorSpec:
    """Read and validate the ``[sensors]`` section of a TOML file (a sensor file, or a parameter file
    that carries one; other sections are ignored); errors name the file and the field. A field left
    out keeps its default: that sensor is ideal in that respect."""
    path = Path(path)
    document = read_toml(path, "sensor file")
    try:
        return SensorSpec(**_entries(document), source=str(path))
    except ParameterError as error:
        raise ParameterError(f"{path}: {error}") from None


def _entries(document: dict) -> dict[str, float]:
    """The ``[sensors] name = [value, "unit"]`` entries as {name: value}, checking names and units."""
    table = document.get("sensors")
    if not isinstance(table, dict):
        raise ParameterError('no [sensors] section: a sensor file holds [sensors] with name = [value, "unit"] entries')
    values: dict[str, float] = {}
    for name, entry in table.items():
        if name not in SENSOR_UNITS:
            raise ParameterError(f"unknown field '{name}' in section [sensors]: the fields are {', '.join(SENSOR_UNITS)}")
        values[name] = entry_value(name, entry, SENSOR_UNITS[name])
    return values


def sensor_spec(name_or_path: str | Path) -> SensorSpec:
    """A preset by name (`PRESETS`) or the sensors of a file."""
    if name_or_path in PRESETS:
        return load_sensors(PRESETS[name_or_path])
    if not Path(name_or_path).is_file():
        raise ParameterError(f"{str(name_or_path)!r} is neither a sensor preset ({', '.join(PRESETS)}) nor a file")
    return load_sensors(name_or_path)


@dataclasses.dataclass(frozen=True, eq=False)
class Reading:
    """What the sensors deliver at one sample; the arrays are read-only."""

    time: float  # s, the sample time k dt
    gyro: np.ndarray  # (3,) rad/s, body FRD, at the sample time
    accel: np.ndarray  # (3,) m/s^2 specific force, body FRD, at the sample time
    gyro_mean: np.ndarray  # (3,) rad/s, the mean over the sample that ends here (the IMU's integral over dt, / dt)
    accel_mean: np.ndarray  # (3,) m/s^2, likewise; both in the body axes at the sample's start
    heading: float  # rad
    gps_position: np.ndarray  # (3,) m NED, the last delivered fix
    gps_velocity: np.ndarray  # (3,) m/s NED
    gps_fix_time: float  # s, the true time the delivered fix describes


class Sensors:
    """The sensors of one flight: `read` them at every sample t = 0, dt, 2 dt, ... with the true
    values; `reset` starts the flight again with the same biases and noise."""

    def __init__(self, spec: SensorSpec, seed: int, dt: float = 0.02):
        if not isinstance(spec, SensorSpec):
            raise InputError(f"spec must be a SensorSpec (see sensor_spec), got {type(spec).__name__}")
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise InputError(f"seed must be a whole number >= 0, got {seed!r}")
        self.spec = spec
        self.seed = int(seed)
        self.dt = _sample_time(dt)
        self.reset()

    def reset(self) -> None:
        """Start again with the same seed: the same biases, the same noise."""
        spec = self.spec
        # the drifts' streams come after the first four, which keep the draws they had before drifts existed
        (self._gyro_stream, self._accel_stream, self._compass_stream, self._gps_stream, self._compass_drift_stream,
         self._gps_drift_stream) = np.random.default_rng(self.seed).spawn(6)
        # drawn whatever the figures, so that every spec of one seed shares the normalised draws
        self._gyro_bias = spec.gyro_bias * self._gyro_stream.standard_normal(3)
        self._accel_bias = spec.accel_bias * self._accel_stream.standard_normal(3)
        self._gps_drift_sigma = np.array([spec.gps_horizontal_drift, spec.gps_horizontal_drift, spec.gps_vertical_drift])
        self._compass_drift = spec.compass_drift * self._compass_drift_stream.standard_normal()  # stationary start
        self._gps_drift = self._gps_drift_sigma * self._gps_drift_stream.standard_normal(3)
        self._samples = 0
        self._history: collections.deque[tuple[int, np.ndarray, np.ndarray, np.ndarray]] = collections.deque()
        self._fix: tuple[int, float, np.ndarray, np.ndarray] | None = None  # (index, time, position, velocity)

    @property
    def gyro_bias(self) -> np.ndarray:
        """The gyro bias the next reading carries (3,) [rad/s]: the truth a bias estimate is compared with."""
        return self._gyro_bias.copy()

    @property
    def accel_bias(self) -> np.ndarray:
        """The accelerometer bias the next reading carries (3,) [m/s^2]."""
        return self._accel_bias.copy()

    @property
    def compass_drift(self) -> float:
        """The compass's slow error the next reading carries [rad]."""
        return float(self._compass_drift)

    @property
    def gps_drift(self) -> np.ndarray:
        """The GPS position's slow error at the next sample (3,) [m NED]: what a fix of that sample carries."""
        return self._gps_drift.copy()

    def read(self, time: float, position_ned, velocity_ned, euler, rates_body, specific_force_body, mean_rates_body=None,
             mean_specific_force_body=None) -> Reading:
        """Called once per sample at t = 0, dt, 2 dt, ... with the TRUE values; keeps the history it needs for the GPS latency.

        position_ned [m] and velocity_ned [m/s] in the earth frame, euler (phi, theta, psi) [rad],
        rates_body (p, q, r) [rad/s] and specific_force_body [m/s^2] in body FRD at the sample time, and
        their means over the sample that ends there (default: the same), in the body axes at its start.
        An IMU delivers both: its newest sample, which a rate loop flies on, and the integral of its
        samples since the last read, on which a navigation filter steps. Each mean carries the same
        bias and white noise as its instant (one draw per sample: the noise is the sensor's, not the
        quantity's).
        """
        index = self._samples
        expected = index * self.dt
        if isinstance(time, bool) or not isinstance(time, (int, float, np.integer, np.floating)) or abs(time - expected) > _TIME_TOLERANCE:
            raise InputError(f"sensors read at t = {time!r} s, but the next sample is t = {expected:.6g} s (k dt, dt = {self.dt:g} s): "
                             "read every sample from t = 0, and reset() or make new Sensors for a new flight")
        position = checked_vector(position_ned, ("north", "east", "down"), "position_ned")
        velocity = checked_vector(velocity_ned, ("north", "east", "down"), "velocity_ned")
        phi_theta_psi = checked_vector(euler, ("phi", "theta", "psi"), "euler")
        rates = checked_vector(rates_body, ("p", "q", "r"), "rates_body")
        force = checked_vector(specific_force_body, ("x", "y", "z"), "specific_force_body")
        mean_rates = rates if mean_rates_body is None else checked_vector(mean_rates_body, ("p", "q", "r"), "mean_rates_body")
        mean_force = force if mean_specific_force_body is None else checked_vector(mean_specific_force_body, ("x", "y", "z"),
                                                                                   "mean_specific_force_body")
        spec = self.spec
        (gyro, gyro_mean), self._gyro_bias = _imu((rates, mean_rates), self._gyro_bias, self._gyro_stream, spec.gyro_noise,
                                                  spec.gyro_bias, spec.gyro_bias_walk, self.dt)
        (accel, accel_mean), self._accel_bias = _imu((force, mean_force), self._accel_bias, self._accel_stream, spec.accel_noise,
                                                     spec.accel_bias, spec.accel_bias_walk, self.dt)
        heading = float(phi_theta_psi[2])
        draw = self._compass_stream.standard_normal()
        if spec.compass_noise > 0.0 or spec.compass_drift > 0.0:
            heading = _wrap(heading + spec.compass_noise * draw + self._compass_drift)
        self._history.append((index, position, velocity, self._gps_drift))
        self._compass_drift = _markov(self._compass_drift, spec.compass_drift, spec.compass_drift_time, self.dt,
                                      self._compass_drift_stream.standard_normal())
        self._gps_drift = _markov(self._gps_drift, self._gps_drift_sigma, spec.gps_drift_time, self.dt,
                                  self._gps_drift_stream.standard_normal(3))
        self._samples += 1
        _, fix_time, fix_position, fix_velocity = self._deliver(expected)
        return Reading(time=expected, gyro=gyro, accel=accel, gyro_mean=gyro_mean, accel_mean=accel_mean, heading=heading,
                       gps_position=fix_position, gps_velocity=fix_velocity, gps_fix_time=fix_time)

    def _deliver(self, time: float) -> tuple[int, float, np.ndarray, np.ndarray]:
        """The newest fix delivered by `time` (the fix of t = 0 before the first delivery), made when it is first delivered."""
        spec = self.spec
        taken = time - spec.gps_latency + _TIME_TOLERANCE  # fixes taken by then are delivered
        fix = max(0, math.floor(taken / self.dt if math.isinf(spec.gps_rate) else taken * spec.gps_rate))
        if self._fix is not None and self._fix[0] == fix:
            return self._fix
        fix_time = fix * self.dt if math.isinf(spec.gps_rate) else fix / spec.gps_rate
        sample = math.floor((fix_time + _TIME_TOLERANCE) / self.dt)  # newest sample at or before the fix
        while self._history[0][0] < sample:  # what later fixes will never need again
            self._history.popleft()
        _, position, velocity, drift = self._history[0]
        draws = self._gps_stream.standard_normal(6)
        sigma = np.array([spec.gps_horizontal_noise, spec.gps_horizontal_noise, spec.gps_vertical_noise])
        position = _noisy(position, sigma, draws[:3], drift, self._gps_drift_sigma)
        velocity = _noisy(velocity, np.full(3, spec.gps_velocity_noise), draws[3:])
        self._fix = (fix, sample * self.dt, position, velocity)
        return self._fix


def _imu(truths: tuple[np.ndarray, ...], bias: np.ndarray, stream: np.random.Generator, noise: float, bias_sigma: float,
         walk: float, dt: float) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """One IMU's readings of `truths` (each truth + bias + the sample's white noise, or the truth itself for an ideal
    sensor) and the bias of the next sample."""
    white, steps = stream.standard_normal(3), stream.standard_normal(3)
    if noise == 0.0 and bias_sigma == 0.0 and walk == 0.0:
        return tuple(read_only(truth) for truth in truths), bias
    error = bias + noise / math.sqrt(dt) * white
    return tuple(read_only(truth + error) for truth in truths), bias + walk * math.sqrt(dt) * steps


def _markov(value, sigma, tau: float, dt: float, draws):
    """A first-order Gauss-Markov process one sample on, exactly: a x + sigma sqrt(1 - a^2) n with a = exp(-dt/tau)
    (zero stays zero without a drift)."""
    if tau == 0.0:
        return value
    a = math.exp(-dt / tau)
    return a * value + sigma * math.sqrt(1.0 - a * a) * draws


def _noisy(truth: np.ndarray, sigma: np.ndarray, draws: np.ndarray, drift=0.0, drift_sigma=0.0) -> np.ndarray:
    """truth plus sigma times the draws plus a drift, leaving the axes without either as they are (bit for bit)."""
    return read_only(np.where((sigma > 0.0) | (np.asarray(drift_sigma) > 0.0), truth + sigma * draws + drift, truth))


def _wrap(angle: float) -> float:
    """`angle` in (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


def read_only(vector: np.ndarray) -> np.ndarray:
    """`vector`, made unwritable: a Reading's arrays are what was read, for every reader alike."""
    vector.flags.writeable = False
    return vector


def _sample_time(dt) -> float:
    number = not isinstance(dt, (bool, np.bool_)) and isinstance(dt, (int, float, np.integer, np.floating))
    if not (number and math.isfinite(dt) and dt > 0.0):
        raise InputError(f"dt must be a positive, finite number of seconds, got {dt!r}")
    return float(dt)
