"""README.md's tables, regenerated from the program's own output.

    python scripts/readme_tables.py [--readme README.md] [--duration 30] [--cases 1 2 ...] [--bench]

Flies the cases with both designs on the MuJoCo plant (`mjheli.scenario_table.run_scenarios`,
about 40 s for all ten) and rewrites what lies between the lines `<!-- table-11-5 start -->` and
`<!-- table-11-5 end -->` of the README; with --bench it also runs scripts/bench.py's `run` (about
three minutes) and rewrites the block between `<!-- bench start -->` and `<!-- bench end -->`.
The rest of the file is left as it is, so the figures the README shows are the ones the code
gives, not ones typed in.
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

from mjheli.cli import duration_argument
from mjheli.scenario_table import ScenarioResult, run_scenarios
from mjheli.scenarios import SCENARIOS

README = Path(__file__).resolve().parents[1] / "README.md"
START, END = "<!-- table-11-5 start -->", "<!-- table-11-5 end -->"
BENCH_START, BENCH_END = "<!-- bench start -->", "<!-- bench end -->"
DESIGNS = ("derived", "paper")  # the table's columns, in this order


def _time(result: ScenarioResult) -> str:
    """A table cell: the time to hover, "never" when not in hover at the end, "diverges" when the flight failed."""
    if result.error is not None:
        return "diverges"
    return "never" if result.time_to_hover_s is None else f"{result.time_to_hover_s:.2f} s"


def table_11_5(results: list[ScenarioResult]) -> str:
    """The markdown table: case, initial offset, time to hover per design, the report's time."""
    by_case: dict[int, dict[str, ScenarioResult]] = {}
    for result in results:
        by_case.setdefault(result.case, {})[result.design] = result
    lines = ["| case | initial offset | " + " | ".join(DESIGNS) + " | report |", "|---" * (len(DESIGNS) + 3) + "|"]
    for case, designs in by_case.items():
        first = next(iter(designs.values()))
        cells = [str(case), first.initial_offset, *(_time(designs[d]) for d in DESIGNS), f"{first.report_time_s:g} s"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def bench_table(result: dict[str, float], targets: dict[str, float]) -> str:
    """The markdown table of scripts/bench.py's `run` result."""
    labels = {
        "plant_python_callback": "MuJoCo plant step, Python callback (compiled rotor)",
        "plant_native_callback": "MuJoCo plant step, native callback",
        "reference_closed_loop": "reference model, closed-loop flight, per step",
        "batch": f"batch of {result['batch_flights']:g} flights, reference model, per flight-step",
        "mujoco_batch": f"batch of {result['batch_flights']:g} flights, MuJoCo (`mujoco.rollout`), per flight-step",
    }
    lines = ["| what | time | ratio to a bare step | target |", "|---|---|---|---|",
             f"| bare RK4 `mj_step` of the plant's model (best of the run) | {result['bare_mj_step_us']:.2f} us | 1 | |"]
    for name, label in labels.items():
        ratio = result[f"{name}_over_bare"]
        met = "met" if ratio <= targets[name] else "missed"
        lines.append(f"| {label} | {result[f'{name}_us']:.2f} us | {ratio:.3f} | <= {targets[name]:g}: {met} |")
    factor = result["reference_closed_loop_real_time_factor"]
    lines.append(f"| reference model, real-time factor of the closed loop | {factor:.0f} x | | |")
    if "startup_s" in result:
        lines.append(f"| `mjheli fly --headless` in a fresh process, kernels cached | {result['startup_s']:.2f} s | | <= 2 s |")
    if "campaign_wall_s" in result:
        extrapolated, target = result["campaign_extrapolated_s"], targets["campaign"]
        lines.append(f"| `mjheli campaign` defaults, {result['campaign_flights']:g} flights of 30 s | {result['campaign_wall_s']:.1f} s "
                     f"| {extrapolated:.0f} s for 10,000 flights | <= {target:g} s: {'met' if extrapolated <= target else 'missed'} |")
    share = result["logging_share_of_flight"]
    lines.append(f"| rerun logging of a 20 s MuJoCo flight (written, synced, read back) | {result['save_recording_wall_s']:.3f} s "
                 f"| {share:.0%} of the flight | |")
    return "\n".join(lines)


def replace_block(text: str, block: str, start_marker: str = START, end_marker: str = END) -> str:
    """`text` with the lines between the two markers replaced by `block`."""
    start, end = text.find(start_marker), text.find(end_marker)
    if start < 0 or end < start:
        raise ValueError(f"the README has no {start_marker} ... {end_marker} block")
    head = text[: start + len(start_marker)]
    return f"{head}\n{block}\n{text[end:]}"


def _rewrite(readme: Path, block: str, *markers: str) -> None:
    """Write `block` into `readme`, read again now: it may have changed while the flights ran."""
    readme.write_text(replace_block(readme.read_text(), block, *markers))


def run(readme: str | Path = README, cases=tuple(SCENARIOS), duration: float = 30.0, bench: bool = False) -> str:
    """Fly `cases` with both designs on the MuJoCo plant, write their table into `readme` and return
    it; with `bench`, the benchmark's table too."""
    readme = Path(readme)
    replace_block(readme.read_text(), "")  # the markers are there: check before the flights
    if bench:
        replace_block(readme.read_text(), "", BENCH_START, BENCH_END)
    table = table_11_5(run_scenarios(cases=cases, plants=("mujoco",), designs=DESIGNS, duration=duration))
    _rewrite(readme, table)
    if bench:
        spec = importlib.util.spec_from_file_location("bench", Path(__file__).with_name("bench.py"))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        table += "\n\n" + bench_table(module.run(), {**module.TARGETS, "campaign": module.CAMPAIGN_TARGET_S})
        _rewrite(readme, table.split("\n\n", 1)[1], BENCH_START, BENCH_END)
    return table


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--readme", type=Path, default=README, help="the file to rewrite (default: the repository's)")
    parser.add_argument("--duration", type=duration_argument, default=30.0, help="seconds per flight (default 30)")
    parser.add_argument("--cases", type=int, nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    parser.add_argument("--bench", action="store_true", help="also run scripts/bench.py and write its table")
    args = parser.parse_args(argv)
    print(run(args.readme, args.cases, args.duration, args.bench))


if __name__ == "__main__":
    main()
