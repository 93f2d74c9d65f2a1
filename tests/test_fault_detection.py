"""Fault detection and accommodation (mjheli.control.fault_detection): thresholds from the false-alarm
rate, the innovations' statistics on fault-free data, the delays of detection, and flights that
survive a GPS dropout and a compass fault."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
from scipy.stats import chi2

from mjheli.conditions.flight_conditions import Conditions, Servos, Turbulence, Wind
from mjheli.conditions.sensor_faults import parse_fault
from mjheli.conditions.sensors import sensor_spec
from mjheli.control import fault_detection
from mjheli.control.fault_detection import (
    CUSUM_SHIFT,
    FALSE_ALARM_RATE,
    GPS_TIMEOUT_FIXES,
    FaultMonitor,
    cusum_threshold,
)
from mjheli.control.guidance import Waypoints, path_error
from mjheli.control.trim import trim
from mjheli.errors import GroundError
from mjheli.flights.fault_replay import replay
from mjheli.flights.mission import controller_for, fly_mission
from mjheli.physics.params import MODEL_DIR, load_params
from mjheli.plants.registry import make_plant
from mjheli.recording.flight_recording import save_recording

from rrd import read_columns, series

RTK = sensor_spec("rtk")
DT = 0.02
G = 9.80665


def hover_truth(seconds: float):
    """A helicopter at rest in the air: what the sensors of a hover without wind read, as `fault_replay.RecordedTruth`."""
    n = round(seconds / DT) + 1
    zeros = np.zeros((n, 3))
    return types.SimpleNamespace(time=np.arange(n) * DT, position=np.tile([0.0, 0.0, -2.0], (n, 1)), velocity=zeros, euler=zeros,
                                 rates=zeros, mean_rates=zeros, mean_force=np.tile([0.0, 0.0, -G], (n, 1)), g=G)


def test_thresholds_come_from_the_false_alarm_rate():
    monitor = FaultMonitor(RTK, DT)
    # the NIS test: one sample in rate / f over its chi-square quantile
    assert chi2.sf(monitor.nis_thresholds["compass"], 1) * 3600.0 / DT == pytest.approx(FALSE_ALARM_RATE, rel=1e-9)
    assert chi2.sf(monitor.nis_thresholds["gps"], 6) * 3600.0 * RTK.gps_rate == pytest.approx(FALSE_ALARM_RATE, rel=1e-9)
    # the CUSUM: Siegmund's ARL0 at h is 2 dof f / rate
    k, h = CUSUM_SHIFT / 2, monitor.cusum_thresholds["gps"]
    b = h + 1.166
    assert (math.exp(2 * k * b) - 2 * k * b - 1) / (2 * k * k) == pytest.approx(2 * 6 * 3600.0 * RTK.gps_rate / FALSE_ALARM_RATE,
                                                                                 rel=1e-9)


def test_the_cusum_threshold_gives_its_run_length():
    """Siegmund's approximation against a simulated one-sided CUSUM on N(0, 1): h for a run length of 2000 samples
    (one statistic: dof 1 and 2 sides make a run length of 2 f / rate) gives it within 10 %."""
    h = cusum_threshold(1, 1000.0, 1.0)  # 2 one-sided statistics, each of ARL0 = 2 * 1000 / 1
    rng = np.random.default_rng(5)
    g, runs = np.zeros(400), np.zeros(400, dtype=int)  # 400 statistics side by side, each run to its first alarm
    n = 0
    while not runs.all():
        n += 1
        g = np.maximum(0.0, g + rng.standard_normal(400) - 0.5 * CUSUM_SHIFT)
        runs[(g > h) & (runs == 0)] = n
    # the run lengths are about exponential: the mean of 400 within 4 of its standard errors (5 %) of 2000, and Siegmund's
    # approximation good to a few per cent at this h
    assert np.mean(runs) == pytest.approx(2000.0, rel=4 / math.sqrt(400) + 0.03)


def _cusum_alarms(monitor: FaultMonitor, z: np.ndarray) -> list[float]:
    """The times of the GPS CUSUM's alarms over whitened innovations `z` (S = I), a fix each 1 / gps_rate s."""
    for k, innovation in enumerate(z):
        monitor.gate("gps", k / RTK.gps_rate, innovation, np.eye(6))
    return [e.time for e in monitor.events if e.test == "cusum"]


def test_the_cusum_finds_a_two_sigma_step_within_its_expected_delay():
    """Page's CUSUM at the GPS's threshold: 20 minutes of white innovations raise nothing, and a 2-sigma step on one
    axis is found within 3 s (Siegmund's expected delay: 0.95 s)."""
    rng = np.random.default_rng(3)
    assert _cusum_alarms(FaultMonitor(RTK, DT, accommodate=False), rng.standard_normal((12000, 6))) == []
    step = rng.standard_normal((1000, 6))
    step[600:, 2] += 2.0
    alarms = _cusum_alarms(FaultMonitor(RTK, DT, accommodate=False), step)
    assert len(alarms) >= 1 and 60.0 <= alarms[0] <= 63.0


def test_the_innovations_are_chi_square_on_fault_free_data():
    """NIS means of a consistent filter: dof (1 for the compass, 6 for a fix), within 4 standard errors of white
    chi-square samples (sqrt(2 dof / n)); no alarm in 20 s."""
    monitor = replay(hover_truth(20.0), RTK, seed=4)
    assert monitor.events == []
    for sensor, dof in (("compass", 1), ("gps", 6)):
        nis = np.array(monitor.nis[sensor])[:, 1]
        assert nis.mean() == pytest.approx(dof, abs=4 * math.sqrt(2 * dof / len(nis))), sensor


def test_a_compass_bias_step_is_found_at_once_and_refused():
    """Every sample of a 0.3 rad step is over the NIS threshold: each is refused by that test, none reaches the CUSUM."""
    monitor = replay(hover_truth(8.0), RTK, seed=4, faults=(parse_fault("compass=bias:0.3@5"),), accommodate=True)
    first = monitor.events[0]
    assert (first.sensor, first.test) == ("compass", "nis") and first.time == pytest.approx(5.0, abs=1e-9)
    assert len(monitor.events) == 1 and "compass" in monitor.faulty and not monitor.excluded  # still faulty: no readmission


def test_a_gps_spike_costs_its_fix_not_the_receiver():
    """1 m on one fix a second: each spike is refused by the NIS test, the fixes between them are fused (their NIS stays
    that of fault-free fixes) and the receiver is never excluded."""
    monitor = replay(hover_truth(9.0), RTK, seed=4, faults=(parse_fault("gps_east=spike:1@5"),), accommodate=True)
    # a spike a second, READMIT_TIME apart: each an alarm of its own, the receiver restored between them, never excluded
    assert {(e.sensor, e.test) for e in monitor.events} == {("gps", "nis"), ("gps", "restored")}
    assert monitor.events[0].time < 5.0 + 0.2 and not monitor.excluded
    times, nis = np.array(monitor.nis["gps"]).T
    between = nis[(times > 5.0) & (nis < monitor.nis_thresholds["gps"])]
    assert len(between) > 30 and between.mean() == pytest.approx(6.0, abs=4 * math.sqrt(12 / len(between)))


def test_a_small_compass_drift_is_found_by_the_cusum():
    """0.01 rad/s: 1.3 standard deviations of the innovation after one second; the CUSUM within 2 s."""
    monitor = replay(hover_truth(9.0), RTK, seed=4, faults=(parse_fault("compass=drift:0.01@5"),), accommodate=True)
    first = monitor.events[0]
    assert first.sensor == "compass" and 5.0 <= first.time <= 7.0


def test_a_gps_dropout_times_out_and_the_gps_comes_back():
    monitor = replay(hover_truth(12.0), RTK, seed=4, faults=(parse_fault("gps=dropout@4:9"),), accommodate=True)
    found, back = monitor.events[0], monitor.events[-1]
    bound = GPS_TIMEOUT_FIXES / RTK.gps_rate + RTK.gps_latency + DT  # the last fix came at most a sample before the onset
    assert (found.sensor, found.test) == ("gps", "timeout") and 4.0 < found.time <= 4.0 + bound
    # fused again with the first fix delivered after the dropout (the newest taken by then), within a fix period of its end
    assert (back.sensor, back.test) == ("gps", "restored") and 9.0 <= back.time <= 9.0 + 1.0 / RTK.gps_rate + DT


# --- flights: r50-flight.toml, rtk, a 5 m/s wind with turbulence, a hold ---
def _hold(faults, accommodate: bool, duration: float = 40.0):
    params = load_params(MODEL_DIR / "r50-flight.toml")
    conditions = Conditions(wind=Wind(5.0, 0.0, 0.0), turbulence=Turbulence(seed=1), servos=Servos())
    return fly_mission(make_plant("mujoco", params), controller_for("derived", params, RTK), trim(params).state, duration,
                       conditions=conditions, sensors=RTK, sensor_seed=1, waypoints=Waypoints.hold((0.0, 0.0, 0.0)),
                       faults=[parse_fault(text) for text in faults], accommodate=accommodate)


def _hold_error(flight, since: float) -> np.ndarray:
    return path_error(flight.state[:, :3], np.zeros((1, 3)))[flight.time >= since]


@pytest.mark.slow
def test_a_15_s_gps_dropout_in_a_hold_does_not_crash():
    """The filter dead-reckons either way (a missing fix is not fused), so the drift is that of the IMU's (README's faults
    table); what accommodation adds is knowing it: the GPS is excluded by its timeout, fused again with its first fix
    after the dropout, and the position loop lets go only past 1 m of 1-sigma, which these 15 s do not reach (0.61 m at
    their end, seed 1, the true error 1.05 m). The bounds: 2 m, and 0.5 m once the GPS has been back for 10 s."""
    flight = _hold(("gps=dropout@10:25",), accommodate=True)
    error = _hold_error(flight, 10.0)
    assert error.max() < 2.0
    assert [(e.sensor, e.test) for e in flight.mission.events] == [("gps", "timeout"), ("gps", "restored")]
    back = flight.mission.events[1].time
    assert 25.0 < back <= 25.0 + RTK.gps_latency + 1.0 / RTK.gps_rate
    covariance = flight.mission.navigation_covariance
    assert np.sqrt(covariance[:, 0, 0] + covariance[:, 1, 1]).max() < fault_detection.POSITION_SIGMA_LIMIT
    assert _hold_error(flight, 35.0).max() < 0.5  # back at the point 10 s after the GPS returned


@pytest.mark.slow
def test_a_gps_refused_for_its_retry_time_is_taken_again():
    """A 0.3 m step on the north fix for 15 s: refused from its first fix, and the dead reckoning drifts past what its
    covariance says (docs/model.md 22.3), so without a reset no fix would pass again. The filter resets to the GPS at
    least GPS_RETRY_TIME after the onset, within the fault. It has then taken the biased fixes, so the good ones after
    the fault are a 0.3 m step of their own: refused, and reset to GPS_RETRY_TIME after the end (seed 1: 22.52 s and
    32.02 s). The hold stays within 2 m of the point (1.83 m measured) and is within 0.5 m from 2 s after the second
    reset (0.46 m)."""
    flight = _hold(("gps_north=bias:0.3@10:25",), accommodate=True)
    resets = [e.time for e in flight.mission.events if e.test == "reset"]
    assert len(resets) >= 2 and 10.0 + fault_detection.GPS_RETRY_TIME <= resets[0] < 25.0
    assert 25.0 + fault_detection.GPS_RETRY_TIME <= resets[1] < 25.0 + fault_detection.GPS_RETRY_TIME + 1.0
    assert _hold_error(flight, 10.0).max() < 2.0
    assert _hold_error(flight, resets[1] + 2.0).max() < 0.5


@pytest.mark.slow
def test_a_noisy_gps_reset_keeps_the_filter_velocity():
    """A receiver whose noise variance grows a hundredfold for 15 s: most fixes fail the NIS test, and 7 s of refusal
    reset the position to a fix. The velocity's variance then grows to the mean velocity innovation of the refused
    fixes, not to one noisy fix's: grown to one fix's 1.3 m/s (down), the next fix was fused at face value, the
    filter took a 1.3 m/s climb for the truth and flew the helicopter into the ground (seed 1, at 25.5 s). Now the hold
    stays within 1 m of the point (0.60 m measured)."""
    flight = _hold(("gps=noise:100@10:25",), accommodate=True)
    assert any(e.test == "reset" for e in flight.mission.events)
    assert _hold_error(flight, 10.0).max() < 1.0


@pytest.mark.slow
def test_a_compass_fault_moves_the_hold_without_accommodation_and_not_with_it():
    """A compass step of 2 rad turns the loop's idea of north by 115 deg: without accommodation the velocity feedback
    pushes the wrong way until the filter's GPS fusion turns the heading back, and the hold is metres off (95th
    percentile 2.80 m, seed 1); with it the first sample is refused (NIS 6e4) and the hold is that of the fault-free
    flight (0.09 m). The monitor names the compass at its first sample either way."""
    for accommodate, bound in ((False, lambda p95: p95 > 2.0), (True, lambda p95: p95 < 0.3)):
        flight = _hold(("compass=bias:2@10",), accommodate=accommodate, duration=25.0)
        found = flight.mission.events[0]
        assert (found.sensor, found.test) == ("compass", "nis") and found.delay == pytest.approx(0.0, abs=1e-9)
        assert bound(np.percentile(_hold_error(flight, 10.0), 95)), accommodate


@pytest.mark.slow
def test_a_crash_carries_what_the_monitor_found():
    """An accelerometer axis without data, replaced by unaccelerated flight's specific force (docs/model.md 22.3), still
    crashes the hold (the README's faults table; seed 1 at 22.3 s); the error carries the monitor's events, the axis
    named at once."""
    with pytest.raises(GroundError) as crash:
        _hold(("accel_x=dropout@10",), accommodate=True, duration=30.0)
    found = crash.value.fault_events[0]
    assert (found.sensor, found.test) == ("accel_x", "no data") and found.delay == pytest.approx(0.0, abs=1e-9)


@pytest.mark.slow
def test_a_stuck_gps_is_excluded_at_its_third_fix_and_restored_after_it():
    """A receiver that repeats its last fix for 15 s: the frozen test excludes it at the third equal fix (the first
    frozen one is delivered gps_latency after the onset), the hold dead-reckons within 2 m (95th percentile from the
    onset, measured 1.60 m; fusing the frozen fixes held 1.35 m, their frozen velocity being a hold's, near zero), and
    it is fused again a READMIT_TIME after its last frozen fix."""
    flight = _hold(("gps=stuck@10:25",), accommodate=True)
    found = flight.mission.events[0]
    assert (found.sensor, found.test) == ("gps", "frozen") and 10.0 < found.time <= 10.0 + RTK.gps_latency + 2 / RTK.gps_rate
    assert np.percentile(_hold_error(flight, 10.0), 95) < 2.0
    assert all(e.test != "reset" for e in flight.mission.events)  # a frozen receiver is never taken again as it is
    back = next(e for e in flight.mission.events if e.test == "restored")
    last_frozen = 25.0 - 1.0 / RTK.gps_rate  # the last fix delivered within the fault
    assert back.sensor == "gps" and back.time == pytest.approx(last_frozen + fault_detection.READMIT_TIME, abs=1.0 / RTK.gps_rate)


def test_a_scalar_innovation_is_whitened_as_cholesky_and_solve_do_it():
    """The compass's S is 1 x 1: nu / sqrt(S), bit for bit what np.linalg.cholesky and np.linalg.solve give."""
    rng = np.random.default_rng(8)
    for _ in range(2000):
        S = np.array([[abs(rng.standard_normal()) * 10.0 ** rng.integers(-12, 5)]])
        innovation = rng.standard_normal(1) * 10.0 ** rng.integers(-6, 3)
        assert np.array_equal(fault_detection._whitened(innovation, S), np.linalg.solve(np.linalg.cholesky(S), innovation))


def test_the_recording_carries_the_events_and_the_faults_interval(tmp_path):
    """A 1.2 s hover with the compass 0.3 rad off from 0.4 to 0.8 s and the gps stuck from 0.6 s, saved and read back:
    `events` holds the monitor's alarms at their times with their delays, `signals/faults/<channel>` is 1 exactly
    while that channel's fault acts."""
    params = load_params(MODEL_DIR / "r50-flight.toml")
    faults = (parse_fault("compass=bias:0.3@0.4:0.8"), parse_fault("gps=stuck@0.6"))
    flight = fly_mission(make_plant("mujoco", params), controller_for("derived", params, RTK), trim(params).state, 1.2,
                         sensors=RTK, sensor_seed=1, waypoints=Waypoints.hold((0.0, 0.0, 0.0)), faults=faults)
    path = save_recording(flight, None, tmp_path / "faults.rrd", params=params)
    columns = read_columns(path)
    times, texts = columns[("/events", "TextLog:text")]
    logged = [(time / 1e9, text[0]) for time, text in zip(times, texts)]
    assert [(e.time, e.text) for e in flight.mission.events] == [(t, text.rpartition(" (")[0]) for t, text in logged]
    assert logged[0][0] == pytest.approx(0.4, abs=1e-9) and logged[0][1].startswith("compass faulty (nis")
    assert logged[0][1].endswith("(0.00 s after the onset)")
    assert any(text.startswith("gps faulty (frozen") for _, text in logged)
    for channel, fault in (("compass", faults[0]), ("gps", faults[1])):
        sampled, acting = series(columns, f"signals/faults/{channel}")
        assert np.array_equal(acting[:, 0], [float(fault.active(t)) for t in sampled / 1e9]), channel
        assert acting.sum() > 0 and acting[0, 0] == 0.0


@pytest.mark.parametrize("preset, limit", [("rtk", 1.0), ("standalone", 3.0 * math.sqrt(2.0 * (0.40287**2 + 1.2086**2)))])
def test_the_position_is_lost_only_beyond_what_the_receiver_itself_gives(preset, limit):
    """The position loop lets go where the horizontal 1-sigma passes 1 m or three times the receiver's
    own sqrt(2 (noise^2 + drift^2)), whichever is larger: a standalone GPS's 1.80 m is its normal (a
    fault-free standalone hold kept 1.8 m and flew without its position loop until this rule)."""
    monitor = FaultMonitor(sensor_spec(preset), 0.02)
    assert monitor.position_limit == pytest.approx(limit, rel=1e-12)
    for sigma, known in ((0.99 * limit, True), (1.01 * limit, False)):
        covariance = np.diag([sigma**2 / 2.0, sigma**2 / 2.0, 1.0])
        assert monitor.position_known(10.0, covariance) is known
