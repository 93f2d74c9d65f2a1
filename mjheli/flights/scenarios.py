"""The report's ten test cases (Table 11.5): starts from hover with the listed offsets."""

from __future__ import annotations

import dataclasses
import math

_UNITS = {"u": "m/s", "v": "m/s", "w": "m/s", "phi": "rad", "theta": "rad", "psi": "rad", "p": "rad/s", "q": "rad/s", "r": "rad/s"}


def _value_text(value: float, unit: str) -> str:
    for denominator in (1, 2, 4):
        if math.isclose(value, math.pi / denominator):
            return "pi" if denominator == 1 else f"pi/{denominator}"
    return f"{value:g} {unit}"


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One test case of Table 11.5: hover trim plus `offsets` (names of STATE_NAMES)."""

    case: int
    offsets: dict[str, float]
    report_time_s: float  # the report's time to hover

    @property
    def description(self) -> str:
        """The offsets as the report writes them, e.g. "u = v = w = 3 m/s, phi = theta = psi = pi/4"."""
        groups: dict[tuple[float, str], list[str]] = {}
        for name, value in self.offsets.items():
            groups.setdefault((value, _UNITS.get(name, "")), []).append(name)
        return ", ".join(" = ".join(names) + " = " + _value_text(value, unit) for (value, unit), names in groups.items())


_VELOCITIES = ("u", "v", "w")
_ANGLES = ("phi", "theta", "psi")
SCENARIOS: dict[int, Scenario] = {
    s.case: s
    for s in (
        Scenario(1, {"u": 14.0}, 16.0),
        Scenario(2, {"v": 8.0}, 9.0),
        Scenario(3, {"w": 60.0}, 2.0),
        Scenario(4, {"phi": math.pi / 2}, 14.0),
        Scenario(5, {"theta": math.pi / 2}, 18.0),
        Scenario(6, {"psi": math.pi / 2}, 10.0),
        Scenario(7, dict.fromkeys(_VELOCITIES, 3.0), 10.0),
        Scenario(8, dict.fromkeys(_ANGLES, math.pi / 4), 14.0),
        Scenario(9, {**dict.fromkeys(_VELOCITIES, 3.0), **dict.fromkeys(_ANGLES, math.pi / 4)}, 16.0),
        Scenario(10, {**dict.fromkeys(_VELOCITIES, 0.2), **dict.fromkeys(_ANGLES, 0.2)}, 10.0),
    )
}
