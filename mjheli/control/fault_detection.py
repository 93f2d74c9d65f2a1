"""Model-based fault detection and isolation on the navigation filter's innovations, and what the loop then trusts.

The navigation filter (`mjheli.control.navigation`) predicts each compass sample and each GPS fix from
the IMU and its model of the sensors' errors; a sensor that delivers what the prediction and its
covariance S = H P H' + R make improbable is faulty. `FaultMonitor.gate` is the filter's gate: it
tests each innovation before it is fused and refuses it once its sensor is found faulty, so the
fault reaches the estimate for no longer than the detection takes; `FaultMonitor.check` tests each
reading for data that is not there or cannot be real. The tests, per sensor:

- "nis": the normalised innovation squared e = nu' S^-1 nu, chi-square with dim nu degrees of freedom
  for a consistent filter (Bar-Shalom, Li and Kirubarajan, "Estimation with Applications to Tracking
  and Navigation", 2001, section 5.4.2), against its quantile of 1 - alpha; one sample over it alarms
  (a step, a spike, a burst of noise);
- "cusum": Page's two-sided CUSUM (E. S. Page, "Continuous inspection schemes", Biometrika 41, 1954)
  on each component of the whitened innovation z = L^-1 nu (S = L L'), N(0, 1) for a consistent
  filter: g+ = max(0, g+ + z - k), g- = max(0, g- - z - k) with k = `CUSUM_SHIFT` / 2, alarming at g > h
  (a drift, a small bias the filter's drift states begin to take up). The CUSUM needs innovations white
  over minutes, not only from one fix to the next: the navigation filter hands the tilt the update its
  horizontal accelerometer biases cannot take (`mjheli.control.navigation`), without which the GPS's
  whitened innovations wandered and a CUSUM summed the wander into alarms (docs/model.md section 22);
- "no data": a NaN reading (an IMU axis or the compass); "timeout": no new GPS fix for
  `GPS_TIMEOUT_FIXES` fix periods past its latency; "frozen": `FROZEN_REPEATS` equal readings in a
  row of a channel with white noise, which a real one never repeats exactly.

The thresholds come from the false-alarm rate, not from the faults: each statistical test of each
sensor may alarm `FALSE_ALARM_RATE` times per hour of fault-free flight. With f tests per hour (50 Hz
for the compass, the GPS rate for the fixes) the NIS test alarms with probability alpha = rate / f
per sample. Page's CUSUM has an average run length to a false alarm of, in Siegmund's approximation
(D. Siegmund, "Sequential Analysis", 1985, eq. 2.56; Montgomery, "Introduction to Statistical
Quality Control", section 9.1.7), ARL0 = (exp(2 k b) - 2 k b - 1) / (2 k^2), b = h + 1.166, for a
one-sided statistic on N(0, 1): the 2 dim nu one-sided statistics of a sensor together alarm at
most `FALSE_ALARM_RATE` per hour if each has ARL0 = 2 dim nu f / rate, which h solves. The
deterministic tests cannot alarm on the modelled sensors' data. Eight tests (NIS and CUSUM of the
compass and the GPS, counted twice over for margin) make at most 0.8 alarms per hour.

Isolation: the sensor whose innovation or reading alarms is the faulty one ("compass", "gps", or an
IMU axis such as "gyro_p"). A gyro or accelerometer fault that is not a dropout or a freeze drives
the attitude and velocity wrong, and so shows in the GPS's and the compass's innovations: it is
detected, but isolated as theirs (scripts/faults.py's table says how often).

Accommodation (`accommodate=True`): a sample over its NIS threshold is refused, the sensor marked
faulty (`faulty`), its other samples fused (a spike costs one fix, not the receiver); only the samples
the NIS test passes go on to the CUSUM, which looks for the small lasting shift among them. A sensor
that the CUSUM or a deterministic test finds faulty is excluded (`excluded`), all its innovations
refused and still tested. One excluded for missing data is fused again with its first data (a
dropout that ends: the fix is still gated, against the covariance dead reckoning has grown); any
other faulty sensor is restored once `READMIT_TIME` has passed without an alarm of its (a freeze
that thaws, a bias that the grown covariance of dead reckoning no longer tells from the truth). A
GPS refused by a statistical test for `GPS_RETRY_TIME` in a row is taken as it is: the filter's
position resets to its fix (`mjheli.control.navigation.RESET`), since by then the dead
reckoning has drifted further than its covariance says and would refuse a good fix for ever.
With the GPS out the filter dead-reckons on the IMU and its position covariance grows;
`position_known` says when the horizontal position's 1-sigma sqrt(P_nn + P_ee) exceeds the larger
of `POSITION_SIGMA_LIMIT` and `POSITION_SIGMA_FACTOR` times what the receiver itself gives,
sqrt(2 (noise^2 + drift^2)) of its horizontal figures (a standalone GPS's 1.8 m is its normal, not
a fault), and the loop then stops holding position (it holds attitude and height: no velocity
asked, no position fed back). Without accommodation the
tests run and log the same way (every alarm at least `REARM_TIME` after the last of its test),
and nothing is excluded.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import brentq
from scipy.stats import chi2

from mjheli.conditions.sensors import Reading, SensorSpec
from mjheli.control.navigation import RESET

FALSE_ALARM_RATE = 0.1  # per hour and test of fault-free flight
CUSUM_SHIFT = 1.0  # the mean shift the CUSUM is designed for, in standard deviations of the innovation
GPS_TIMEOUT_FIXES = 5  # fix periods without a new fix
FROZEN_REPEATS = 3  # equal readings in a row
REARM_TIME = 1.0  # s between two logged alarms of one test, without accommodation
READMIT_TIME = 1.0  # s without an alarm before a sensor excluded by a statistical test is fused again
DATA_TESTS = ("no data", "timeout")  # a sensor these excluded is fused again with its first data
# The GPS refused this long by a statistical test (not frozen, not missing) is taken again as it is: by then dead reckoning
# has drifted further than its covariance says (docs/model.md 22.3) and a good fix fails the NIS test for ever. ArduPilot's
# EKF resets its position to the GPS after the same time without airspeed (AP_NavEKF3, gpsRetryTimeNoTAS_ms = 7000).
GPS_RETRY_TIME = 7.0  # s
# The position loop holds a point while the filter knows its horizontal position to 1 m (1-sigma, drms):
# a choice, ten times the RTK hold's 95th percentile in wind (the README's position table); past it the
# helicopter holds attitude and height and drifts only as its velocity estimate does.
POSITION_SIGMA_LIMIT = 1.0  # m
POSITION_SIGMA_FACTOR = 3.0  # times the receiver's own horizontal 1-sigma
_SIEGMUND_CORRECTION = 1.166  # Siegmund's b = h + 1.166 for N(0, 1) steps
IMU_CHANNELS = ("gyro_p", "gyro_q", "gyro_r", "accel_x", "accel_y", "accel_z")


@dataclasses.dataclass(frozen=True)
class FaultEvent:
    """What the monitor said at `time`: a `sensor` found faulty by a `test`, or the loop's state changing."""

    time: float  # s
    sensor: str  # "compass", "gps", an IMU axis of IMU_CHANNELS, or "position" (the position loop)
    test: str  # "nis", "cusum", "no data", "timeout", "frozen"; "restored", "reset"; "position lost", "position held"
    text: str
    delay: float = math.nan  # s since the onset of the injected fault acting then (set by the flight loop), nan for none

    def with_delay(self, delay: float) -> FaultEvent:
        return dataclasses.replace(self, delay=float(delay))


def nis_threshold(dof: int, per_hour: float, rate: float = FALSE_ALARM_RATE) -> float:
    """The chi-square quantile with `dof` degrees of freedom that one of `per_hour` samples exceeds `rate` times per hour."""
    return float(chi2.isf(rate / per_hour, dof))


def cusum_threshold(dof: int, per_hour: float, rate: float = FALSE_ALARM_RATE, shift: float = CUSUM_SHIFT) -> float:
    """h of the 2 dof one-sided CUSUMs of k = shift / 2 that together alarm `rate` times per hour (Siegmund's ARL0)."""
    k = 0.5 * shift
    run_length = 2 * dof * per_hour / rate

    def excess(h: float) -> float:
        b = h + _SIEGMUND_CORRECTION
        return math.log(math.expm1(2.0 * k * b) - 2.0 * k * b) - math.log(2.0 * k * k * run_length)

    return float(brentq(excess, 0.0, 100.0))


class _Cusum:
    """Page's two-sided CUSUM on each component of a whitened innovation."""

    def __init__(self, dof: int, threshold: float):
        self.threshold, self.k = threshold, 0.5 * CUSUM_SHIFT
        self.high, self.low = np.zeros(dof), np.zeros(dof)

    def step(self, z: np.ndarray) -> bool:
        self.high = np.maximum(0.0, self.high + z - self.k)
        self.low = np.maximum(0.0, self.low - z - self.k)
        return bool(max(self.high.max(), self.low.max()) > self.threshold)

    def reset(self) -> None:
        self.high[:], self.low[:] = 0.0, 0.0


def _whitened(innovation: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """z = L^-1 nu with S = L L' (Cholesky): N(0, I) for a consistent filter. A scalar S divides by its square
    root, bit for bit what np.linalg.cholesky and np.linalg.solve give it (tests/test_fault_detection.py)."""
    if covariance.shape == (1, 1):
        return innovation / math.sqrt(covariance[0, 0])
    return np.linalg.solve(np.linalg.cholesky(covariance), innovation)


class FaultMonitor:
    """The tests of one flight (see the module docstring): the navigation filter's `gate`, and `check`
    each reading before the filter takes it. `events` is what it found, in order; `faulty` the sensors
    with an alarm not yet READMIT_TIME old, and `excluded` those of them it refuses whole."""

    def __init__(self, spec: SensorSpec, dt: float, accommodate: bool = True, rate: float = FALSE_ALARM_RATE):
        self.spec, self.dt, self.accommodate = spec, float(dt), bool(accommodate)
        per_hour = {"compass": 3600.0 / self.dt, "gps": 3600.0 * min(spec.gps_rate, 1.0 / self.dt)}
        dofs = {"compass": 1, "gps": 6}
        self.nis_thresholds = {name: nis_threshold(dofs[name], per_hour[name], rate) for name in dofs}
        self.cusum_thresholds = {name: cusum_threshold(dofs[name], per_hour[name], rate) for name in dofs}
        self._cusums = {name: _Cusum(dofs[name], self.cusum_thresholds[name]) for name in dofs}
        self._gps_timeout = GPS_TIMEOUT_FIXES / min(spec.gps_rate, 1.0 / self.dt) + spec.gps_latency
        # white noise on a channel makes exact repeats impossible: only then is a freeze a fault
        noisy = {"gyro": spec.gyro_noise > 0.0, "accel": spec.accel_noise > 0.0, "heading": spec.compass_noise > 0.0,
                 "gps": min(spec.gps_horizontal_noise, spec.gps_vertical_noise, spec.gps_velocity_noise) > 0.0}
        self._frozen_checked = noisy
        self._repeats: dict[str, int] = {}
        self._previous: Reading | None = None
        self._fix_time, self._fix_seen_at = math.nan, 0.0
        self._failing: dict[str, float] = {}  # sensor: the time of its last alarm
        self._cause: dict[str, str] = {}  # sensor: the test that excluded it
        self._gps_refused_since = math.nan  # the first of the GPS's fixes refused in a row [s]
        self.faulty: set[str] = set()
        self.excluded: set[str] = set()
        self.events: list[FaultEvent] = []
        self._last_alarm: dict[tuple[str, str], float] = {}
        self._position_known = True
        receiver = math.sqrt(2.0 * (spec.gps_horizontal_noise**2 + spec.gps_horizontal_drift**2))
        self.position_limit = max(POSITION_SIGMA_LIMIT, POSITION_SIGMA_FACTOR * receiver)  # m, `position_known`
        self.nis: dict[str, list[tuple[float, float]]] = {"compass": [], "gps": []}  # (time, NIS) of every innovation tested

    # --- the filter's gate ---
    def gate(self, sensor: str, time: float, innovation: np.ndarray, covariance: np.ndarray) -> bool:
        """Test one innovation of `sensor` ("compass" or "gps"); whether the filter may fuse it."""
        z = _whitened(innovation, covariance)
        nis = float(z @ z)
        self.nis[sensor].append((time, nis))
        over = nis > self.nis_thresholds[sensor]
        if over:
            self._alarm(time, sensor, "nis", f"NIS {nis:.4g} over {self.nis_thresholds[sensor]:.4g}")
        elif sensor not in self.excluded and self._cusums[sensor].step(z):
            self._cusums[sensor].reset()
            self._alarm(time, sensor, "cusum", f"CUSUM over {self.cusum_thresholds[sensor]:.4g}")
        refused = self.accommodate and (over or sensor in self.excluded)
        if sensor == "gps":
            return self._gps_decision(time, refused)
        return not refused

    def _gps_decision(self, time: float, refused: bool):
        """Whether to fuse this fix, or `RESET` to it: refused by a statistical test for `GPS_RETRY_TIME` in a row (a
        refusal for frozen data begins the count again: such data is never taken)."""
        statistical = "gps" not in self.excluded or self._cause["gps"] == "cusum"
        if not (refused and statistical):
            self._gps_refused_since = math.nan
            return not refused
        if math.isnan(self._gps_refused_since):
            self._gps_refused_since = time
        if time - self._gps_refused_since < GPS_RETRY_TIME - 1e-9:
            return False
        self.faulty.discard("gps")
        self.excluded.discard("gps")
        self._cusums["gps"].reset()
        self.events.append(FaultEvent(time, "gps", "reset", f"gps refused for {time - self._gps_refused_since:.2f} s: the position "
                                                            "reset to its fix"))
        self._gps_refused_since = math.nan
        return RESET

    # --- the readings ---
    def check(self, reading: Reading) -> None:
        """The deterministic tests of one reading: no data, a GPS timeout, frozen channels; the sensors that may come back."""
        time = reading.time
        for axis, name in enumerate(IMU_CHANNELS):
            field = reading.gyro if axis < 3 else reading.accel
            if math.isnan(field[axis % 3]):
                self._alarm(time, name, "no data", "reads NaN")
        if math.isnan(reading.heading):
            self._alarm(time, "compass", "no data", "reads NaN")
        if reading.gps_fix_time != self._fix_time:
            self._fix_time, self._fix_seen_at = reading.gps_fix_time, time
        elif time - self._fix_seen_at > self._gps_timeout + 1e-9:
            self._alarm(time, "gps", "timeout", f"no new fix for {time - self._fix_seen_at:.2f} s")
        self._check_frozen(reading)
        self._previous = reading
        for sensor in sorted(self.faulty):
            quiet = time - self._failing[sensor]
            data = sensor in self.excluded and self._cause[sensor] in DATA_TESTS
            if quiet > 1e-9 and (data or quiet >= READMIT_TIME - 1e-9):
                self.faulty.discard(sensor)
                self.excluded.discard(sensor)
                if sensor in self._cusums:
                    self._cusums[sensor].reset()
                why = "data again" if data else f"no alarm for {READMIT_TIME:g} s"
                self.events.append(FaultEvent(time, sensor, "restored", f"{sensor}: {why}, fused again"))

    def _check_frozen(self, reading: Reading) -> None:
        previous = self._previous
        if previous is None:
            return
        pairs = {}
        if self._frozen_checked["gyro"]:
            pairs |= {name: (reading.gyro[i], previous.gyro[i]) for i, name in enumerate(IMU_CHANNELS[:3])}
        if self._frozen_checked["accel"]:
            pairs |= {name: (reading.accel[i], previous.accel[i]) for i, name in enumerate(IMU_CHANNELS[3:])}
        if self._frozen_checked["heading"]:
            pairs["compass"] = (reading.heading, previous.heading)
        if self._frozen_checked["gps"] and reading.gps_fix_time != previous.gps_fix_time:
            pairs["gps"] = (tuple(reading.gps_position) + tuple(reading.gps_velocity),
                            tuple(previous.gps_position) + tuple(previous.gps_velocity))
        for name, (now, before) in pairs.items():  # NaN equals nothing: no data is not a freeze
            repeats = self._repeats.get(name, 0) + 1 if now == before else 0
            self._repeats[name] = repeats
            if repeats + 1 >= FROZEN_REPEATS:
                self._alarm(reading.time, name, "frozen", f"{repeats + 1} equal readings in a row")

    # --- what the loop may trust ---
    def position_known(self, time: float, covariance: np.ndarray) -> bool:
        """Whether the filter knows the horizontal position well enough to hold a point (`position_limit`);
        always with accommodation off. A change is logged."""
        if not self.accommodate:
            return True
        sigma = math.sqrt(float(covariance[0, 0] + covariance[1, 1]))
        known = sigma <= self.position_limit
        if known != self._position_known:
            self._position_known = known
            what = ("position held", f"horizontal 1-sigma {sigma:.2f} m: holding the point again") if known else \
                ("position lost", f"horizontal 1-sigma {sigma:.2f} m over {self.position_limit:.3g} m: holding attitude and height")
            self.events.append(FaultEvent(time, "position", *what))
        return known

    def _alarm(self, time: float, sensor: str, test: str, text: str) -> None:
        """Log an alarm; accommodating, mark the sensor faulty or, for any test but the NIS, exclude it (each logged once)."""
        self._failing[sensor] = time
        if self.accommodate:
            if test != "nis" and sensor not in self.excluded:
                self.faulty.add(sensor)
                self.excluded.add(sensor)
                self._cause[sensor] = test
                self.events.append(FaultEvent(time, sensor, test, f"{sensor} faulty ({test}: {text}): excluded"))
            elif sensor not in self.faulty:
                self.faulty.add(sensor)
                self.events.append(FaultEvent(time, sensor, test, f"{sensor} faulty ({test}: {text}): its samples over it refused"))
            return
        last = self._last_alarm.get((sensor, test), -math.inf)
        if time - last >= REARM_TIME - 1e-9:
            self.events.append(FaultEvent(time, sensor, test, f"{sensor} faulty ({test}: {text})"))
        self._last_alarm[(sensor, test)] = time


def faulty_sensor(channel: str) -> str:
    """The sensor the monitor names for a fault on `channel` (`mjheli.conditions.sensor_faults.CHANNELS`): "gps" for any
    of the receiver's channels, the channel itself for the compass and the IMU's axes."""
    return "gps" if channel.startswith("gps") else channel


def alarms(events) -> list[FaultEvent]:
    """A flight's alarms: its `events` less the position loop's changes and the sensors' returns."""
    return [event for event in events if event.sensor != "position" and event.test not in ("restored", "reset")]


def first_detection(events, onset: float) -> FaultEvent | None:
    """The first alarm at or after `onset` [s] among a flight's `events`, None for none: what detected a fault
    begun then, and which sensor it named."""
    return next((event for event in alarms(events) if event.time >= onset - 1e-9), None)
