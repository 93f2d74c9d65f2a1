"""What a campaign's table says: recovery per design with its confidence interval, times to
hover, the failures by kind, the MuJoCo cross-check, and the worst flights (as text, and as
rerun recordings). A landing campaign's (`mjheli campaign --mission`, a table with the touchdown
columns) says the same of its landings: the share landed within the limits, its interval, the
other outcomes, and the touchdown figures' median, 95th percentile and worst.

Works on the Parquet table alone (`pyarrow.parquet.read_table(path)`), so a file written on
another machine or by an older run is summarised the same way.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from scipy.stats import binomtest

from mjheli.flights.batch import REASONS
from mjheli.flights.scenario_table import text_table
from mjheli.flights.touchdown import LIMITS

SEVERITY = ("controller", "diverged", "ground", "rotor", "singular", "never")  # worst first; then the slowest recoveries
# A landing campaign's, worst first; then the hardest touchdowns.
LANDING_SEVERITY = ("controller", "diverged", "tipped over", "ground", "rotor", "rough landing", "never")
CONFIDENCE = 0.95
# The touchdown figures a landing campaign's summary gives: column, label, unit, scale from the column's SI unit.
TOUCHDOWN_FIGURES = (
    ("liftoff_time", "lift-off time", "s", 1.0), ("touchdown_time", "touchdown time", "s", 1.0),
    ("touchdown_vertical_speed", "touchdown, down", "m/s", 1.0), ("touchdown_horizontal_speed", "touchdown, across", "m/s", 1.0),
    ("touchdown_position_error", "from the landing point", "m", 1.0), ("touchdown_bounce", "bounce", "cm", 100.0),
    ("touchdown_ground_roll", "roll on the ground", "deg", 180.0 / math.pi),
    ("touchdown_ground_pitch", "pitch on the ground", "deg", 180.0 / math.pi),
)


def is_landing(table: pa.Table) -> bool:
    """Whether `table` is a landing campaign's (it has the touchdown columns)."""
    return "touchdown_time" in table.column_names


@dataclasses.dataclass(frozen=True)
class DesignSummary:
    """One design's flights in a campaign."""

    design: str
    flights: int
    counts: dict[str, int]  # outcome -> flights
    recovery: float  # share of flights that reached hover (a landing campaign's: that landed within the limits)
    recovery_low: float  # Clopper-Pearson interval of `recovery` at CONFIDENCE
    recovery_high: float
    median_time_s: float  # of the flights that reached hover; NaN if none did
    p95_time_s: float
    judged_on_mujoco: int  # flights that met the reference model's Euler singularity, judged by their MuJoCo flight
    cross_checked: int  # flights judged on the reference model and flown again on the MuJoCo plant
    cross_check_agree: int  # ... whose outcome there was the same
    goal: str = "hover"  # the outcome `recovery` counts: "hover", or "landed" in a landing campaign
    touchdown: dict[str, tuple[float, float, float]] = dataclasses.field(default_factory=dict)  # column -> (median, p95, worst)


def summarise(table: pa.Table) -> list[DesignSummary]:
    """One summary per design, in the order the designs appear in the table. The outcomes are the
    controller's: a flight the reference model could not fly past its Euler singularity counts
    as its flight on the MuJoCo plant (`judged_by`); the cross-check compares the others. A landing
    campaign's recovery is its share landed, its times the touchdown times of those, and its
    touchdown figures are those of the flights that touched down (landed or not)."""
    landing = is_landing(table)
    goal = "landed" if landing else "hover"
    designs = np.array(table["design"].to_pylist())
    outcomes = np.array(table["outcome"].to_pylist())
    times = table["touchdown_time" if landing else "time_to_hover"].to_numpy(zero_copy_only=False)
    on_mujoco = np.array(table["judged_by"].to_pylist()) == "mujoco"
    mujoco = np.array(table["mujoco_outcome"].to_pylist(), dtype=object)
    summaries = []
    for design in dict.fromkeys(designs.tolist()):
        mine = designs == design
        flights = int(mine.sum())
        recovered = int((outcomes[mine] == goal).sum())
        interval = binomtest(recovered, flights).proportion_ci(CONFIDENCE, method="exact")
        hover_times = times[mine & (outcomes == goal)]
        checked = mine & ~on_mujoco & (mujoco != None)  # noqa: E711 (element-wise on an object array)
        summaries.append(DesignSummary(
            design=design, flights=flights,
            counts={name: int((outcomes[mine] == name).sum()) for name in (("landed", *LANDING_SEVERITY) if landing else REASONS)},
            recovery=recovered / flights, recovery_low=float(interval.low), recovery_high=float(interval.high),
            median_time_s=float(np.median(hover_times)) if len(hover_times) else math.nan,
            p95_time_s=float(np.percentile(hover_times, 95)) if len(hover_times) else math.nan,
            judged_on_mujoco=int((mine & on_mujoco).sum()),
            cross_checked=int(checked.sum()), cross_check_agree=int((mujoco[checked] == outcomes[checked]).sum()),
            goal=goal, touchdown=_touchdown_figures(table, mine) if landing else {},
        ))
    return summaries


def _touchdown_figures(table: pa.Table, rows: np.ndarray) -> dict[str, tuple[float, float, float]]:
    """Per touchdown column, (median, 95th percentile, largest) over `rows` where it is known; NaNs where it never is."""
    figures = {}
    for column, *_ in TOUCHDOWN_FIGURES:
        values = table[column].to_numpy(zero_copy_only=False)[rows]
        values = values[~np.isnan(values)]
        figures[column] = ((float(np.median(values)), float(np.percentile(values, 95)), float(values.max())) if len(values)
                           else (math.nan,) * 3)
    return figures


def worst_flights(table: pa.Table, count: int = 5, design: str | None = None) -> pa.Table:
    """The `count` worst rows (of one design, or all): failures by SEVERITY, then the slowest to
    hover; ties by flight number."""
    if design is not None:
        table = table.filter(pc.equal(table["design"], design))
    outcomes = table["outcome"].to_pylist()
    severity = LANDING_SEVERITY if is_landing(table) else SEVERITY
    rank = np.array([severity.index(o) if o in severity else len(severity) for o in outcomes])
    hardest = "touchdown_vertical_speed" if is_landing(table) else "time_to_hover"
    times = np.nan_to_num(table[hardest].to_numpy(zero_copy_only=False), nan=0.0)
    order = np.lexsort((table["flight"].to_numpy(), -times, rank))
    return table.take(pa.array(order[:count]))


def _seconds(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.2f} s"


def summary_rows(summaries: list[DesignSummary]) -> list[list[str]]:
    """The side-by-side table as cells, header first: design, recovery share with its interval,
    median and 95th-percentile time to hover, the failures by kind, the flights judged on the
    MuJoCo plant, and the cross-check; for a landing campaign the share landed, the median and
    95th-percentile touchdown time of those flights and the other outcomes."""
    if summaries and summaries[0].goal == "landed":
        rows = [["design", "flights", "landed", f"{CONFIDENCE:.0%} interval", "median touchdown", "95th percentile",
                 *LANDING_SEVERITY]]
        for s in summaries:
            rows.append([s.design, str(s.flights), f"{s.recovery:.2%}", f"{s.recovery_low:.2%} - {s.recovery_high:.2%}",
                         _seconds(s.median_time_s), _seconds(s.p95_time_s), *(str(s.counts[name]) for name in LANDING_SEVERITY)])
        return rows
    header = ["design", "flights", "reach hover", f"{CONFIDENCE:.0%} interval", "median time", "95th percentile", *SEVERITY,
              "judged on MuJoCo", "MuJoCo agrees"]
    rows = [header]
    for s in summaries:
        rows.append([
            s.design, str(s.flights), f"{s.recovery:.2%}", f"{s.recovery_low:.2%} - {s.recovery_high:.2%}",
            _seconds(s.median_time_s), _seconds(s.p95_time_s), *(str(s.counts[name]) for name in SEVERITY),
            str(s.judged_on_mujoco), f"{s.cross_check_agree} of {s.cross_checked}" if s.cross_checked else "-",
        ])
    return rows


def touchdown_rows(summaries: list[DesignSummary]) -> list[list[str]]:
    """A landing campaign's touchdown figures as cells, header first: per design and figure the
    median, 95th percentile and worst (largest) over the flights that touched down, and its limit."""
    rows = [["design", "figure", "median", "95th percentile", "worst", "limit"]]
    for s in summaries:
        for column, label, unit, scale in TOUCHDOWN_FIGURES:
            limit = LIMITS.get(column.removeprefix("touchdown_"))
            rows.append([s.design, f"{label} [{unit}]", *("-" if math.isnan(v) else f"{scale * v:.3g}" for v in s.touchdown[column]),
                         "-" if limit is None else f"{'< ' if limit[1] else '<= '}{scale * limit[0]:.3g}"])
    return rows


def format_summary(summaries: list[DesignSummary]) -> str:
    """`summary_rows` as aligned text; for a landing campaign the touchdown figures' table below."""
    text = text_table(summary_rows(summaries))
    if summaries and summaries[0].goal == "landed":
        text += "\n\ntouchdown figures (the flights that touched down):\n" + text_table(touchdown_rows(summaries))
    return text


def format_detection(table: pa.Table) -> str:
    """A campaign with sensor faults (its fault_ columns): per design and faulted channel, the share of the faults
    detected and isolated, the median and 95th-percentile detection delay, the alarms before the onsets, and the
    flights that ended in a failure (neither hover nor the end of the flight)."""
    rows = [["design", "channel", "flights", "detected", "isolated", "delay median", "delay p95", "alarms before onset", "failed"]]
    designs, channels = np.array(table["design"].to_pylist()), np.array(table["fault_channel"].to_pylist())
    detected, isolated = table["fault_detected"].to_numpy(zero_copy_only=False), table["fault_isolated"].to_numpy(zero_copy_only=False)
    delays = table["fault_delay"].to_numpy(zero_copy_only=False).astype(float)  # null (none found) -> nan
    early, outcomes = table["fault_false_alarms"].to_numpy(), np.array(table["outcome"].to_pylist())
    for design in dict.fromkeys(designs.tolist()):
        for channel in sorted(set(channels[designs == design].tolist())):
            mine = (designs == design) & (channels == channel)
            n, found = int(mine.sum()), delays[mine & detected]
            timing = [f"{np.median(found):.2f} s", f"{np.percentile(found, 95):.2f} s"] if len(found) else ["-", "-"]
            rows.append([design, channel, str(n), f"{int(detected[mine].sum())}/{n}", f"{int(isolated[mine].sum())}/{n}", *timing,
                         str(int(early[mine].sum())), str(int((mine & ~np.isin(outcomes, ("hover", "never"))).sum()))])
    return text_table(rows)


def start_text(row: dict, digits: int = 3) -> str:
    """A row's start as offsets from trim of the sampled states, e.g. "u = 3.1, psi = -2.9"."""
    return ", ".join(f"{key.removeprefix('start_')} = {row[key]:.{digits}g}" for key in row if key.startswith("start_"))


def format_worst(worst: pa.Table) -> str:
    lines = []
    for row in worst.to_pylist():
        time = "" if row["time_to_hover"] is None else f" ({row['time_to_hover']:.2f} s to hover)"
        start = start_text(row)  # none in a landing campaign: every flight starts at rest
        lines.append(f"  flight {row['flight']} ({row['design']}): {row['outcome']}{time}: {row['reason']}"
                     + (f"\n    from {start}" if start else ""))
    return "\n".join(lines)


def _ending(outcome: str, time_to_hover: float | None, failed_at: float | None) -> str:
    """An outcome with its time to hover or failure time, e.g. "diverged at 0.72 s"."""
    when = failed_at if time_to_hover is None else time_to_hover
    return outcome if when is None else f"{outcome} at {when:.2f} s"


def _mismatch(row: dict, again) -> str | None:
    """How a flight flown again (a one-flight `BatchResult`) ended otherwise than its campaign row
    says, or None where it reproduces the row's outcome and time."""
    def known(value: float) -> float | None:
        return None if math.isnan(value) else float(value)

    flown = (again.outcome[0], known(again.time_to_hover[0]), known(again.failed_at[0]))
    if flown == (row["outcome"], row["time_to_hover"], row["failed_at"]):
        return None
    return (f"flown again it ended {_ending(*flown)}, not {_ending(row['outcome'], row['time_to_hover'], row['failed_at'])} "
            "as in the campaign")


def record_worst(worst: pa.Table, campaign, directory: str | Path) -> list[str]:
    """Fly each worst flight of `campaign` (a `mjheli.campaigns.campaign.Campaign`) again exactly as
    the campaign flew it (its conditions, seeds, sensors, servos, parameters, design, duration
    and height, on the plant that judged it), replay its inputs on the other plants (as `mjheli
    fly` does) and save one rerun recording per flight in `directory`, up to where the flight
    ended. Returns a line per flight: the file (and, where the flight flown again does not end
    as its row says, how), or why none was written."""
    from mjheli.campaigns.campaign import fly_again
    from mjheli.control.controller import SAMPLE_TIME
    from mjheli.errors import MjheliError
    from mjheli.flights.flight import replays_on_other_plants
    from mjheli.recording.flight_recording import save_recording

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    rows = worst.to_pylist()
    flown = fly_again(campaign, [(row["flight"], row["design"], row["judged_by"]) for row in rows])
    lines = []
    for row, (params, again) in zip(rows, flown):
        flight, design, plant = row["flight"], row["design"], row["judged_by"]
        label = f"  flight {flight} ({design})"
        trajectory = again.trajectories.get(0)
        if trajectory is None:
            lines.append(f"{label}: not recorded: flown again it failed within its first {SAMPLE_TIME:g} s")
            continue
        path = directory / f"flight-{flight}-{design}.rrd"
        mismatch = _mismatch(row, again)
        description = f"campaign flight {flight}, {design} design: {row['outcome']} on the {plant} plant: {row['reason']}"
        try:
            replays, notes = replays_on_other_plants(trajectory, params)
            text = "\n".join([description, *([] if mismatch is None else [mismatch]), *notes])
            save_recording(trajectory, replays, path, description=text, params=params)
        except MjheliError as error:
            lines.append(f"{label}: not recorded: {str(error).splitlines()[0]}")
        else:
            lines.append(f"{label}: {path}" + ("" if mismatch is None else f" ({mismatch})"))
    return lines
