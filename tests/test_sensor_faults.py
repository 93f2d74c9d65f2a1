"""Sensor fault injection (mjheli.conditions.sensor_faults): the specs, the file, and that a fault changes
only its channel, only in its interval, while a flight without faults reads exactly what the sensors give."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjheli import cli
from mjheli.conditions.sensor_faults import CHANNELS, SPIKE_PERIOD, FaultInjector, SensorFault, load_faults, parse_fault
from mjheli.conditions.sensors import Sensors, sensor_spec
from mjheli.errors import InputError, ParameterError

DT = 0.02
RTK = sensor_spec("rtk")
G = 9.81
FIELDS = ("gyro", "accel", "gyro_mean", "accel_mean", "heading", "gps_position", "gps_velocity", "gps_fix_time")


def readings(faults=(), seconds: float = 4.0, seed: int = 3):
    """The readings of a helicopter turning slowly in hover, through the injector."""
    sensors = Sensors(RTK, seed=seed, dt=DT)
    injector = FaultInjector(faults, RTK, seed, DT)
    out = []
    for k in range(round(seconds / DT)):
        t = k * DT
        out.append(injector.apply(sensors.read(t, (0.1 * t, 0.0, -1.0), (0.1, 0.0, 0.0), (0.0, 0.0, 0.2 * t), (0.0, 0.0, 0.2),
                                               (0.0, 0.0, -G))))
    return out


def values(rows, field):
    return np.array([np.atleast_1d(getattr(r, field)).astype(float) for r in rows])


def test_parse_the_issue_examples():
    assert parse_fault("gyro_p=stuck@12") == SensorFault("gyro_p", "stuck", 0.0, 12.0)
    assert parse_fault("gps=dropout@20:35") == SensorFault("gps", "dropout", 0.0, 20.0, 35.0)
    assert parse_fault("compass=bias:0.3@15") == SensorFault("compass", "bias", 0.3, 15.0)
    assert parse_fault("compass=bias:0.3@15").label == "compass=bias:0.3@15"


@pytest.mark.parametrize("text, words", [
    ("compass=bias:0.3", "CHANNEL=KIND"), ("sonar=bias:1@3", "unknown sensor channel"), ("compass=melt@3", "unknown fault kind"),
    ("compass=bias@3", "needs a finite size"), ("compass=stuck:2@3", "takes no size"), ("compass=bias:x@3", "must be numbers"),
    ("compass=noise:0.5@3", "at least 1"), ("gps=bias:1@3", "one of its axes"), ("gps_north=dropout@3", "whole receiver"),
    ("compass=bias:0.3@5:4", "must come after"), ("compass=bias:0.3@0", "after the flight's first sample"),
])
def test_bad_specs_are_named(text, words):
    with pytest.raises(InputError, match=words):
        parse_fault(text)


def _refused(arguments: list[str], capsys) -> str:
    """`mjheli ARGUMENTS` in this process: exit status 2 and one line, no traceback; that line."""
    with pytest.raises(SystemExit) as exit:
        cli.main(arguments)
    assert exit.value.code == 2
    stderr = capsys.readouterr().err
    assert "Traceback" not in stderr
    return stderr.strip().splitlines()[-1]


def test_the_cli_refuses_a_bad_fault_in_one_line(capsys):
    assert "unknown fault kind 'melt'" in _refused(["fly", "--headless", "--sensors", "rtk", "--fault", "compass=melt@3"], capsys)
    assert "give --sensors" in _refused(["fly", "--headless", "--fault", "compass=bias:1@3"], capsys)


def test_fault_file(tmp_path):
    path = tmp_path / "faults.toml"
    path.write_text('[[fault]]\nchannel = "gps"\nkind = "dropout"\nstart = [20.0, "s"]\nend = [35.0, "s"]\n'
                    '[[fault]]\nchannel = "gyro_r"\nkind = "drift"\nsize = [0.01, "rad/s/s"]\nstart = [5.0, "s"]\n')
    assert load_faults(path) == (SensorFault("gps", "dropout", 0.0, 20.0, 35.0), SensorFault("gyro_r", "drift", 0.01, 5.0))
    path.write_text('[[fault]]\nchannel = "compass"\nkind = "bias"\nsize = [0.3, "deg"]\nstart = [5.0, "s"]\n')
    with pytest.raises(ParameterError, match="fault 1: field 'size' must be given in 'rad'"):
        load_faults(path)


def test_no_fault_reads_the_sensors_bit_for_bit():
    plain = Sensors(RTK, seed=3, dt=DT)
    for row in readings(()):
        truth = plain.read(row.time, (0.1 * row.time, 0.0, -1.0), (0.1, 0.0, 0.0), (0.0, 0.0, 0.2 * row.time), (0.0, 0.0, 0.2),
                           (0.0, 0.0, -G))
        for field in FIELDS:
            assert np.array_equal(getattr(row, field), getattr(truth, field))


def _changed(fault: SensorFault) -> dict[str, np.ndarray]:
    """Per field, the samples (rows) and axes where the faulted readings differ from the fault-free ones (NaN counts)."""
    clean, faulty = readings(()), readings((fault,))
    out = {}
    for field in FIELDS:
        a, b = values(clean, field), values(faulty, field)
        out[field] = ~((a == b) | (np.isnan(a) & np.isnan(b)))
    return out


@pytest.mark.parametrize("fault", [parse_fault(text) for text in (
    "gyro_p=stuck@1:2", "gyro_q=bias:0.1@1:2", "gyro_r=drift:0.05@1:2", "accel_x=noise:100@1:2", "accel_y=spike:2@1:2",
    "accel_z=dropout@1:2", "compass=bias:0.3@1:2", "compass=stuck@1:2", "compass=dropout@1:2", "gps_north=bias:1@1:2",
    "gps_velocity_east=drift:0.5@1:2", "gps_down=spike:1@1:2", "gps=noise:100@1:2", "gps=stuck@1:2", "gps=dropout@1:2")])
def test_a_fault_changes_only_its_channel_in_its_interval(fault):
    changed = _changed(fault)
    field, axis, _ = CHANNELS[fault.channel]
    times = np.arange(round(4.0 / DT)) * DT
    inside = (times >= fault.start - 1e-9) & (times < fault.end - 1e-9)
    gps = field in ("gps", "gps_position", "gps_velocity")
    mine = {"gps": ("gps_position", "gps_velocity", "gps_fix_time")}.get(field, (field, f"{field}_mean") if field in ("gyro", "accel")
                                                                           else (field,))
    for name, rows in changed.items():
        if name not in mine:
            assert not rows.any(), f"{fault.label} changed {name}"
            continue
        columns = rows if axis is None or name == "gps_fix_time" else rows[:, [axis]]
        others = np.delete(rows, axis, axis=1) if axis is not None and name != "gps_fix_time" and rows.shape[1] > 1 else None
        assert others is None or not others.any(), f"{fault.label} changed another axis of {name}"
        touched = columns.any(axis=1)
        # a GPS fault acts on the fixes delivered in the interval, which are held until the next (0.1 s at 10 Hz)
        late = 0.1 + 1e-9 if gps else 0.0
        assert not touched[(times < fault.start - 1e-9) | (times >= fault.end + late)].any(), f"{fault.label}: {name} outside"
        if fault.kind not in ("noise",) or RTK.gyro_noise > 0:
            assert touched[inside].any() or (name == "gps_fix_time" and fault.kind != "dropout"), f"{fault.label}: {name} untouched"


def test_each_kind_does_what_it_says():
    clean, times = readings(()), np.arange(200) * DT
    inside = (times >= 1.0 - 1e-9) & (times < 2.0 - 1e-9)
    q = values(clean, "gyro")[:, 1]
    bias = values(readings((parse_fault("gyro_q=bias:0.1@1:2"),)), "gyro")[:, 1]
    assert np.allclose(bias[inside] - q[inside], 0.1, rtol=0, atol=1e-15)
    drift = values(readings((parse_fault("gyro_q=drift:0.05@1:2"),)), "gyro")[:, 1]
    assert np.allclose(drift[inside] - q[inside], 0.05 * (times[inside] - 1.0), rtol=0, atol=1e-15)
    stuck = values(readings((parse_fault("gyro_q=stuck@1:2"),)), "gyro")[:, 1]
    assert np.all(stuck[inside] == q[49])  # the last value before the start
    spikes = values(readings((parse_fault("compass=spike:0.5@1:3"),)), "heading")[:, 0] - values(clean, "heading")[:, 0]
    assert np.flatnonzero(spikes).tolist() == [50, 50 + round(SPIKE_PERIOD / DT)]
    assert spikes[50] == pytest.approx(0.5) and spikes[100] == pytest.approx(-0.5)
    # noise: the variance times k, so an extra white noise of sqrt(k - 1) sigma per sample
    extra = values(readings((parse_fault("gyro_q=noise:101@0.02"),), seconds=40.0), "gyro")[:, 1] - values(readings((), 40.0), "gyro")[:, 1]
    sigma = RTK.gyro_noise / math.sqrt(DT) * 10.0
    n = len(extra) - 1
    assert np.std(extra[1:]) == pytest.approx(sigma, rel=4.0 / math.sqrt(2 * n))  # 4 standard errors of a sample's std
    # dropout: NaN for an IMU axis, no new fix for the GPS
    assert np.isnan(values(readings((parse_fault("accel_z=dropout@1:2"),)), "accel")[inside, 2]).all()
    fix_times = values(readings((parse_fault("gps=dropout@1:2"),)), "gps_fix_time")[:, 0]
    assert np.all(fix_times[inside] == fix_times[49]) and fix_times[-1] > fix_times[49]
