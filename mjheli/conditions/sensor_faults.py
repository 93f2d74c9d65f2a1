"""Sensor faults: a channel that sticks, steps, drifts, grows noisy, spikes or stops, over an interval of the flight.

The report's Perspectives: "Since a helicopter is vulnerable to wrong sensor information, there is a
potential for using model based fault detection to avoid a possible crash of the helicopter, if a
sensor supplies wrong information or stops functioning". A `SensorFault` names one channel of
`CHANNELS`, a kind of `KINDS`, a size and the interval [start, end) it acts in; a `FaultInjector`
applies a list of them to each `mjheli.conditions.sensors.Reading` after `Sensors.read`, so the
sensors' own random streams are untouched: without faults every reading is the one `Sensors` gave,
and a fault changes only its channel, only in its interval.

Channels and the unit of a size (a drift's is that unit per second):

- gyro_p, gyro_q, gyro_r [rad/s]: one rate gyro axis (its instant and its mean over the sample);
- accel_x, accel_y, accel_z [m/s^2]: one accelerometer axis;
- compass [rad]: the heading;
- gps_north, gps_east, gps_down [m]: one axis of the fix's position; gps_velocity_north,
  gps_velocity_east, gps_velocity_down [m/s]: one of its velocity;
- gps: the whole receiver (its position and velocity together): stuck, noise or dropout.

Kinds, in the interval:

- stuck: the channel repeats the last value it delivered before the start (the GPS keeps delivering
  fixes, with new fix times, of frozen values);
- bias: + size; drift: + size (t - start), a ramp;
- noise: the white noise's variance times size (size >= 1: an extra white noise of sqrt(size - 1) times the
  sensor file's standard deviation per sample, or per fix, drawn from a stream of its own);
- spike: + size on one sample (one fix) every `SPIKE_PERIOD` from the start, the sign alternating;
- dropout: no data: an IMU axis or the compass reads NaN (the navigation filter and the loop must
  skip it), the GPS delivers no new fix (the reading keeps the last fix's time and values: a filter
  knows a fix is new by `Reading.gps_fix_time`).

A GPS fault acts on the fixes delivered in its interval (a fix is faulted once, when delivered, and held as it is).
From the command line a fault is ``CHANNEL=KIND[:SIZE]@START[:END]`` (`parse_fault`), in a file the
``[[fault]]`` tables of `load_faults`. A campaign draws one fault per flight from a `FaultRange`,
``CHANNEL[,CHANNEL...]=KIND[:SIZE_LOW..SIZE_HIGH]@ONSET_LOW..ONSET_HIGH[+LENGTH]`` (`parse_fault_range`).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from mjheli.conditions.sensors import Reading, SensorSpec, read_only
from mjheli.errors import InputError, ParameterError
from mjheli.physics.params import entry_value, read_toml

_TIME_TOLERANCE = 1e-9  # s, as mjheli.conditions.sensors
# channel: (the Reading's field, its axis or None for a scalar, the unit of a size)
CHANNELS: dict[str, tuple[str, int | None, str]] = {
    "gyro_p": ("gyro", 0, "rad/s"), "gyro_q": ("gyro", 1, "rad/s"), "gyro_r": ("gyro", 2, "rad/s"),
    "accel_x": ("accel", 0, "m/s^2"), "accel_y": ("accel", 1, "m/s^2"), "accel_z": ("accel", 2, "m/s^2"),
    "compass": ("heading", None, "rad"),
    "gps_north": ("gps_position", 0, "m"), "gps_east": ("gps_position", 1, "m"), "gps_down": ("gps_position", 2, "m"),
    "gps_velocity_north": ("gps_velocity", 0, "m/s"), "gps_velocity_east": ("gps_velocity", 1, "m/s"),
    "gps_velocity_down": ("gps_velocity", 2, "m/s"),
    "gps": ("gps", None, ""),
}
KINDS = ("stuck", "bias", "drift", "noise", "spike", "dropout")
SIZED = ("bias", "drift", "noise", "spike")  # the kinds that take a size
_RECEIVER_KINDS = ("stuck", "noise", "dropout")  # what the whole receiver (channel gps) takes
SPIKE_PERIOD = 1.0  # s between spikes
_MEAN_FIELDS = {"gyro": "gyro_mean", "accel": "accel_mean"}  # an IMU axis's mean over the sample carries its fault too
FAULT_STREAM = 0xFA17  # the noise faults' stream: spawned apart from the sensors' own (mjheli.conditions.sensors)


def size_unit(channel: str, kind: str) -> str:
    """The unit of a fault's size: the channel's, per second for a drift, '1' for noise (a variance factor), '' without a size."""
    if kind not in SIZED:
        return ""
    if kind == "noise":
        return "1"
    unit = CHANNELS[channel][2]
    return f"{unit}/s" if kind == "drift" else unit


@dataclasses.dataclass(frozen=True)
class SensorFault:
    """One fault: `kind` on `channel` from `start` to `end` [s] (inf: to the end of the flight), of `size` in `size_unit`."""

    channel: str
    kind: str
    size: float = 0.0
    start: float = 0.0
    end: float = math.inf

    def __post_init__(self) -> None:
        if self.channel not in CHANNELS:
            raise InputError(f"unknown sensor channel {self.channel!r}: the channels are {', '.join(CHANNELS)}")
        if self.kind not in KINDS:
            raise InputError(f"unknown fault kind {self.kind!r}: the kinds are {', '.join(KINDS)}")
        if self.channel == "gps" and self.kind not in _RECEIVER_KINDS:
            raise InputError(f"the whole GPS (channel gps) takes {', '.join(_RECEIVER_KINDS)}; give a {self.kind} on one of its axes "
                             "(gps_north, ..., gps_velocity_down)")
        if self.kind == "dropout" and self.channel.startswith("gps_"):
            raise InputError(f"a dropout is of the whole receiver: give gps=dropout, not {self.channel}=dropout")
        for name in ("size", "start", "end"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)) or math.isnan(value):
                raise InputError(f"the fault's {name} must be a number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.kind in SIZED:
            if not math.isfinite(self.size) or self.size == 0.0:
                raise InputError(f"a {self.kind} fault needs a finite size other than 0 in {size_unit(self.channel, self.kind)}, "
                                 f"got {self.size:g}")
            if self.kind == "noise" and self.size < 1.0:
                raise InputError(f"a noise fault multiplies the variance by its size, which must be at least 1, got {self.size:g}")
        elif self.size != 0.0:
            raise InputError(f"a {self.kind} fault takes no size, got {self.size:g}")
        if not (math.isfinite(self.start) and self.start > 0.0):
            raise InputError(f"the fault's start must be a time after the flight's first sample (> 0 s), got {self.start:g}")
        if not self.end > self.start:
            raise InputError(f"the fault's end ({self.end:g} s) must come after its start ({self.start:g} s)")

    def active(self, time: float) -> bool:
        """Whether the fault acts at `time` [s]: start <= time < end."""
        return self.start - _TIME_TOLERANCE <= time < self.end - _TIME_TOLERANCE

    @property
    def label(self) -> str:
        """The fault as `parse_fault` reads it."""
        size = f":{self.size:g}" if self.kind in SIZED else ""
        end = "" if math.isinf(self.end) else f":{self.end:g}"
        return f"{self.channel}={self.kind}{size}@{self.start:g}{end}"


def parse_fault(text: str) -> SensorFault:
    """``CHANNEL=KIND[:SIZE]@START[:END]``, e.g. gyro_p=stuck@12, gps=dropout@20:35, compass=bias:0.3@15 (sizes in `size_unit`)."""
    form = "give CHANNEL=KIND[:SIZE]@START[:END], e.g. compass=bias:0.3@15 or gps=dropout@20:35"
    channel, equals, rest = str(text).partition("=")
    what, at, times = rest.partition("@")
    if not (equals and at and channel and what and times):
        raise InputError(f"fault {text!r}: {form}")
    kind, _, size = what.partition(":")
    start, _, end = times.partition(":")
    try:
        numbers = [float(size) if size else 0.0, float(start), float(end) if end else math.inf]
    except ValueError:
        raise InputError(f"fault {text!r}: the size and the times must be numbers; {form}") from None
    try:
        return SensorFault(channel.strip(), kind.strip(), *numbers)
    except InputError as error:
        raise InputError(f"fault {text!r}: {error}") from None


@dataclasses.dataclass(frozen=True)
class FaultRange:
    """The faults a campaign draws, one per flight (`draw`): a channel of `channels` chosen with equal chances, the
    size uniform in `size` (none for stuck and dropout), the onset uniform in `onset` [s], lasting `length` s (inf: to
    the end of the flight). Each corner of the range must be a valid `SensorFault`."""

    channels: tuple[str, ...]
    kind: str
    size: tuple[float, float] = (0.0, 0.0)
    onset: tuple[float, float] = (1.0, 1.0)
    length: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(self.channels))
        if not self.channels or len(set(self.channels)) != len(self.channels):
            raise InputError(f"a fault range names each channel once, got {', '.join(self.channels) or 'none'}")
        for name in ("size", "onset"):
            low, high = (float(bound) for bound in getattr(self, name))
            if not low <= high:
                raise InputError(f"the fault range's {name} {low:g}..{high:g}: the low end must not exceed the high one")
            object.__setattr__(self, name, (low, high))
        object.__setattr__(self, "length", float(self.length))
        if self.kind in SIZED and self.size[0] < 0.0 < self.size[1]:
            raise InputError(f"the fault range's size {self.size[0]:g}..{self.size[1]:g} spans 0, which is no {self.kind}: "
                             "give a range of one sign")
        for channel in self.channels:
            for size in self.size:
                for onset in self.onset:  # each corner a fault, or the error it would be
                    SensorFault(channel, self.kind, size, onset, onset + self.length)

    def draw(self, rng: np.random.Generator) -> SensorFault:
        """One fault: four draws from `rng` (channel, size, onset, in that order, whatever the kind)."""
        channel = self.channels[int(rng.integers(len(self.channels)))]
        size = rng.uniform(*self.size)
        onset = rng.uniform(*self.onset)
        return SensorFault(channel, self.kind, size if self.kind in SIZED else 0.0, onset, onset + self.length)

    def to_dict(self) -> dict:
        return {"channels": list(self.channels), "kind": self.kind, "size": list(self.size), "onset": list(self.onset),
                "length": None if math.isinf(self.length) else self.length}

    @property
    def label(self) -> str:
        """The range as `parse_fault_range` reads it."""
        size = f":{self.size[0]:g}..{self.size[1]:g}" if self.kind in SIZED else ""
        length = "" if math.isinf(self.length) else f"+{self.length:g}"
        return f"{','.join(self.channels)}={self.kind}{size}@{self.onset[0]:g}..{self.onset[1]:g}{length}"


def parse_fault_range(text: str) -> FaultRange:
    """``CHANNEL[,CHANNEL...]=KIND[:SIZE_LOW..SIZE_HIGH]@ONSET_LOW..ONSET_HIGH[+LENGTH]``, e.g.
    compass=bias:0.05..0.5@10..20 or gps=dropout@10..20+15 (a bound alone, such as @12, fixes it)."""
    form = "give CHANNEL[,CHANNEL...]=KIND[:SIZE_LOW..SIZE_HIGH]@ONSET_LOW..ONSET_HIGH[+LENGTH], e.g. compass=bias:0.05..0.5@10..20"
    channels, equals, rest = str(text).partition("=")
    what, at, times = rest.partition("@")
    if not (equals and at and channels and what and times):
        raise InputError(f"fault range {text!r}: {form}")
    kind, _, size = what.partition(":")
    onset, plus, length = times.partition("+")

    def bounds(part: str) -> tuple[float, float]:
        low, dots, high = part.partition("..")
        return float(low), float(high if dots else low)

    try:
        numbers = (bounds(size) if size else (0.0, 0.0), bounds(onset), float(length) if plus else math.inf)
    except ValueError:
        raise InputError(f"fault range {text!r}: the sizes, onsets and length must be numbers; {form}") from None
    try:
        return FaultRange(tuple(channel.strip() for channel in channels.split(",")), kind.strip(), *numbers)
    except InputError as error:
        raise InputError(f"fault range {text!r}: {error}") from None


def load_faults(path: str | Path) -> tuple[SensorFault, ...]:
    """The ``[[fault]]`` tables of a TOML file: channel = "...", kind = "...", size = [value, "unit"] (`size_unit`;
    left out for stuck and dropout), start = [value, "s"], end = [value, "s"] (left out: to the end)."""
    path = Path(path)
    document = read_toml(path, "fault file")
    tables = document.get("fault")
    if not isinstance(tables, list) or not tables:
        raise ParameterError(f"{path}: no [[fault]] tables: each holds channel, kind, size, start and end")
    faults = []
    for number, table in enumerate(tables, 1):
        try:
            unknown = set(table) - {"channel", "kind", "size", "start", "end"}
            if unknown:
                raise ParameterError(f"unknown field {sorted(unknown)[0]!r}: a fault has channel, kind, size, start, end")
            channel, kind = table.get("channel"), table.get("kind")
            if not isinstance(channel, str) or not isinstance(kind, str):
                raise ParameterError('channel and kind must be given as strings, e.g. channel = "compass", kind = "bias"')
            if "start" not in table:
                raise ParameterError('start must be given, e.g. start = [15.0, "s"]')
            unit = size_unit(channel, kind) if channel in CHANNELS and kind in KINDS else ""
            size = entry_value("size", table["size"], unit) if "size" in table else 0.0
            end = entry_value("end", table["end"], "s") if "end" in table else math.inf
            faults.append(SensorFault(channel, kind, size, entry_value("start", table["start"], "s"), end))
        except (ParameterError, InputError) as error:
            raise ParameterError(f"{path}: fault {number}: {error}") from None
    return tuple(faults)


def white_sigma(spec: SensorSpec, channel: str, dt: float) -> float:
    """The standard deviation of one sample (one fix) of a channel's white noise, as `spec` gives it."""
    field, axis, _ = CHANNELS[channel]
    if field == "gyro":
        return spec.gyro_noise / math.sqrt(dt)
    if field == "accel":
        return spec.accel_noise / math.sqrt(dt)
    if field == "heading":
        return spec.compass_noise
    if field == "gps_velocity":
        return spec.gps_velocity_noise
    return spec.gps_vertical_noise if axis == 2 else spec.gps_horizontal_noise


class FaultInjector:
    """Applies `faults` to the readings of one flight: `apply` every sample's Reading, in order from t = 0."""

    def __init__(self, faults, spec: SensorSpec, seed: int, dt: float):
        self.faults = tuple(faults)
        for fault in self.faults:
            if not isinstance(fault, SensorFault):
                raise InputError(f"faults must be SensorFault (see parse_fault), got {type(fault).__name__}")
        self.spec, self.dt = spec, float(dt)
        self._stream = np.random.default_rng([int(seed), FAULT_STREAM])
        self._last: dict[str, np.ndarray] = {}  # the values last delivered, per field (a fault's "last value")
        self._held: dict[SensorFault, dict[str, np.ndarray]] = {}  # a stuck fault's values
        self._raw_fix_time: float | None = None  # the sensors' newest fix
        self._fix: dict[str, np.ndarray] | None = None  # the fix delivered, as faulted when it came
        self._spiked: dict[SensorFault, int] = {}  # the spikes applied so far

    def marks(self, time: float) -> dict[str, bool]:
        """Per faulted channel, whether a fault acts on it at `time`."""
        marks = {fault.channel: False for fault in self.faults}
        for fault in self.faults:
            marks[fault.channel] |= fault.active(time)
        return marks

    def apply(self, reading: Reading) -> Reading:
        """The reading as the faults deliver it (the same object without faults acting on it or its fix)."""
        time = reading.time
        fields = {name: np.array(getattr(reading, name), dtype=float)
                  for name in ("gyro", "accel", "gyro_mean", "accel_mean", "heading")}
        for fault in self.faults:
            field, axis, _ = CHANNELS[fault.channel]
            if field in _MEAN_FIELDS or field == "heading":
                if fault.active(time):
                    for name in (field, _MEAN_FIELDS.get(field)):
                        if name is not None:
                            self._fault_value(fault, fields, name, axis, time)
                else:
                    self._held.pop(fault, None)
        fix_time, fix = self._gps(reading, time)
        for name, values in fields.items():
            self._last[name] = values.copy()
        if not self.faults:
            return reading
        return dataclasses.replace(reading, gyro=read_only(fields["gyro"]), accel=read_only(fields["accel"]),
                                   gyro_mean=read_only(fields["gyro_mean"]), accel_mean=read_only(fields["accel_mean"]),
                                   heading=float(fields["heading"]), gps_position=read_only(fix["gps_position"].copy()),
                                   gps_velocity=read_only(fix["gps_velocity"].copy()), gps_fix_time=fix_time)

    def _fault_value(self, fault: SensorFault, fields: dict, name: str, axis: int | None, time: float) -> None:
        """Apply `fault` to fields[name] (its `axis`, or the scalar) in place."""
        index = () if axis is None else axis
        if fault.kind == "stuck":
            held = self._held.setdefault(fault, {})
            if name not in held:
                held[name] = self._last.get(name, fields[name]).copy()  # before the first reading: its own value
            fields[name][index] = held[name][index]
        elif fault.kind == "dropout":
            fields[name][index] = math.nan
        else:
            fields[name][index] += self._offset(fault, time, name)

    def _offset(self, fault: SensorFault, time: float, name: str) -> float:
        """What a bias, drift, noise or spike adds at `time` (the mean of an IMU sample gets the instant's: one error per sample)."""
        if fault.kind == "bias":
            return fault.size
        if fault.kind == "drift":
            return fault.size * (time - fault.start)
        if fault.kind == "noise":
            if name in _MEAN_FIELDS.values():
                return self._noise_drawn
            sigma = white_sigma(self.spec, fault.channel, self.dt)
            self._noise_drawn = math.sqrt(fault.size - 1.0) * sigma * self._stream.standard_normal()
            return self._noise_drawn
        due = math.floor((time - fault.start) / SPIKE_PERIOD + _TIME_TOLERANCE) + 1  # spikes due by now
        if name in _MEAN_FIELDS.values():
            return self._spike_drawn
        count = self._spiked.get(fault, 0)
        self._spike_drawn = 0.0
        if due > count:
            self._spiked[fault] = due
            self._spike_drawn = fault.size * (1.0 if count % 2 == 0 else -1.0)
        return self._spike_drawn

    def _gps(self, reading: Reading, time: float) -> tuple[float, dict[str, np.ndarray]]:
        """The fix to deliver: the sensors' newest, faulted once when it is first delivered, or the held one."""
        new = self._raw_fix_time is None or abs(reading.gps_fix_time - self._raw_fix_time) > _TIME_TOLERANCE
        self._raw_fix_time = reading.gps_fix_time
        if not new:
            return self._fix_time, self._fix
        fix = {"gps_position": np.array(reading.gps_position, dtype=float), "gps_velocity": np.array(reading.gps_velocity, dtype=float)}
        for fault in self.faults:
            field, axis, _ = CHANNELS[fault.channel]
            if not fault.channel.startswith("gps") or not fault.active(time):
                continue
            if fault.kind == "dropout":
                if self._fix is not None:
                    return self._fix_time, self._fix  # no new fix
                continue  # the receiver's first fix, before the flight: there is no older one to keep
            names = ("gps_position", "gps_velocity") if field == "gps" else (field,)
            for name in names:
                if fault.kind == "stuck":
                    held = self._held.setdefault(fault, {})
                    if name not in held:
                        held[name] = (self._fix or fix)[name].copy()
                    fix[name] = held[name].copy() if axis is None else _with(fix[name], axis, held[name][axis])
                elif axis is None:  # noise of the whole receiver, per axis
                    sigma = np.array([white_sigma(self.spec, channel, self.dt) for channel in _GPS_AXES[name]])
                    fix[name] = fix[name] + math.sqrt(fault.size - 1.0) * sigma * self._stream.standard_normal(3)
                else:
                    fix[name][axis] += self._offset(fault, time, name)
        for fault in self.faults:
            if fault.channel.startswith("gps") and fault.kind == "stuck" and not fault.active(time):
                self._held.pop(fault, None)
        self._fix_time, self._fix = float(reading.gps_fix_time), fix
        return self._fix_time, fix


_GPS_AXES = {"gps_position": ("gps_north", "gps_east", "gps_down"),
             "gps_velocity": ("gps_velocity_north", "gps_velocity_east", "gps_velocity_down")}


def _with(vector: np.ndarray, axis: int, value: float) -> np.ndarray:
    changed = vector.copy()
    changed[axis] = value
    return changed

