"""Flying the catalogue of Table 11.5 on several plants and designs, and its text table."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable

from mjheli.control.controller import HoverController
from mjheli.control.interface import controller_name
from mjheli.errors import EulerSingularityError, MjheliError
from mjheli.flights.flight import fly, initial_state, largest_velocity_difference, saturation_share, time_to_hover
from mjheli.flights.scenarios import SCENARIOS
from mjheli.physics.params import R50, Params
from mjheli.physics.state import INPUT_NAMES
from mjheli.plants.registry import make_plant


@dataclasses.dataclass
class ScenarioResult:
    """One flight of `run_scenarios`; `dataclasses.asdict` gives the JSON of `mjheli scenarios --json`."""

    case: int
    plant: str
    design: str
    initial_offset: str  # as the report writes it
    report_time_s: float
    time_to_hover_s: float | None = None  # None: not in hover at the end
    peak_saturation: dict[str, float] | None = None  # input -> fraction of samples clipped
    max_velocity_difference_m_s: float | None = None  # mujoco vs reference, same case and design
    error: str | None = None  # why the flight could not be flown


def run_scenarios(
    cases: Iterable[int] = tuple(SCENARIOS),
    plants: Iterable[str] = ("mujoco", "reference"),
    designs: Iterable[str] = ("derived",),
    duration: float = 30.0,
    progress: Callable[[int, int, str], None] | None = None,
    params: Params = R50,
    controllers: Iterable = (),
) -> list[ScenarioResult]:
    """Fly every case x plant x design of Table 11.5; one result per flight, in that order.

    Where two or more plants flew the same case and design, `max_velocity_difference_m_s` is the
    largest |body velocity| difference between them. A flight that fails (a divergence, the
    reference model at theta = pi/2, a controller that fails) gets `error` and the others go on.
    `controllers` are flown beside the designs, each a `mjheli.control.interface.Controller` named
    in the results by its name.
    """
    cases, plants = list(cases), list(plants)
    controllers = {design: HoverController(design, params) for design in designs} | {controller_name(c): c for c in controllers}
    designs = list(controllers)
    plant_objects = {name: make_plant(name, params) for name in plants}
    total = len(cases) * len(plants) * len(designs)
    results: list[ScenarioResult] = []
    for case in cases:
        scenario = SCENARIOS[case]
        start = initial_state(scenario.offsets, params)
        for design in designs:
            flown = []
            for name in plants:
                result = ScenarioResult(case, name, design, scenario.description, scenario.report_time_s)
                try:
                    trajectory = fly(plant_objects[name], controllers[design], start, duration, scenario=case)
                except EulerSingularityError as error:
                    where = f"cannot fly from {scenario.description}" if plant_objects[name].time == 0.0 else "met"
                    result.error = f"{name} model {where} (Euler singularity): {error}"
                except MjheliError as error:
                    result.error = f"{name} flight failed: {error}"
                else:
                    result.time_to_hover_s = time_to_hover(trajectory)
                    result.peak_saturation = saturation_share(trajectory)
                    flown.append(trajectory)
                results.append(result)
                if progress is not None:
                    progress(len(results), total, f"case {case} {name} {design}")
            if len(flown) > 1:
                difference = max(largest_velocity_difference(flown[0].state, other.state) for other in flown[1:])
                for result in results[-len(plants) :]:
                    result.max_velocity_difference_m_s = difference
    return results


def format_table(results: list[ScenarioResult]) -> str:
    """A text table of `run_scenarios` results: time to hover vs the report, saturation shares
    [% of samples] per input and, where several plants flew, their largest difference in body
    velocity."""
    with_difference = any(r.max_velocity_difference_m_s is not None for r in results)
    header = ["case", "initial offset", "plant", "design", "hover [s]", "report [s]", *(f"sat {n} %" for n in INPUT_NAMES)]
    if with_difference:
        header.append("max |dv| [m/s]")
    rows = [header]
    notes = []
    for r in results:
        saturation = r.peak_saturation
        row = [
            str(r.case), r.initial_offset, r.plant, r.design,
            "-" if r.time_to_hover_s is None else f"{r.time_to_hover_s:.2f}", f"{r.report_time_s:g}",
            *(("-" if saturation is None else f"{100 * saturation[n]:.1f}") for n in INPUT_NAMES),
        ]
        if with_difference:
            difference = r.max_velocity_difference_m_s
            row.append("-" if difference is None else f"{difference:.2e}")
        rows.append(row)
        if r.error:
            notes.append(f"case {r.case} {r.plant} {r.design}: {r.error}")
    return "\n".join([text_table(rows), *notes])


def text_table(rows: list[list[str]]) -> str:
    """Rows of cells (the first the header) as aligned text columns, a rule under the header."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(row, widths)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * width for width in widths))
    return "\n".join(lines)
