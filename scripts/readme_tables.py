"""README.md's tables, regenerated from the program's own output.

    python scripts/readme_tables.py [--readme README.md] [--duration 30] [--cases 1 2 ...] [--bench] [--campaign N]

Flies the cases with both designs on the MuJoCo plant (`mjheli.flights.scenario_table.run_scenarios`,
about 40 s for all ten) and rewrites what lies between the lines `<!-- table-11-5 start -->` and
`<!-- table-11-5 end -->` of the README; with --bench it also runs scripts/bench.py's `run` (about
three minutes) and rewrites the block between `<!-- bench start -->` and `<!-- bench end -->`;
with --campaign N it flies `mjheli campaign`'s default envelope with N flights and every design
(about 30 s per 1,000 flights and design here), rewrites the block between `<!-- campaign start -->`
and `<!-- campaign end -->` and writes the campaign's figures to docs/figures/; with --flight-id
it writes scripts/flight_id.py's comparison and Table 11.5 flown with models/r50-flight.toml
between `<!-- flight-id start -->` and `<!-- flight-id end -->`, and the Bode plots to
docs/figures/; with --position it flies scripts/position_hold.py's table (about 10 min on 2 cores)
and writes its table between `<!-- position start -->` and `<!-- position end -->`, and the
flown squares to docs/figures/square.png; with --paper it writes scripts/paper_controller.py's
tables (about a minute) between `<!-- paper start -->` and `<!-- paper end -->`, in the README and
in docs/model.md, and its figure to docs/figures/paper_cases.png. It always writes the shipped PPO
policy's training record (scripts/train_ppo.py) between `<!-- ppo start -->` and `<!-- ppo end -->`;
with --landing it flies scripts/landing.py's judged take-offs and landings (about 10 min) and
writes their table between `<!-- landing start -->` and `<!-- landing end -->`; with --trim it writes
scripts/trim_sweep.py's modes across airspeed (about 10 s) between `<!-- trim start -->` and
`<!-- trim end -->`, and its trim curves and root locus to docs/figures/; with --faults it flies
scripts/faults.py's sensor faults (about half an hour on 2 cores) and writes its table between
`<!-- faults start -->` and `<!-- faults end -->`; with --envelope it flies
scripts/envelope_flights.py's judged flights of the scheduled and the derived design (about 15 min
here) and writes their table between `<!-- envelope start -->` and `<!-- envelope end -->`.
The rest of the file is left as it is, so the figures the README shows are the ones the code
gives, not ones typed in.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from mjheli.campaigns.campaign import Campaign, run_campaign
from mjheli.campaigns.figures import write_figures
from mjheli.campaigns.report import summarise, summary_rows
from mjheli.cli import duration_argument
from mjheli.control.controllers import CONTROLLERS, make_controller
from mjheli.control.design import BASE_DESIGNS
from mjheli.envs.policy import HOVER_PPO
from mjheli.flights.scenario_table import ScenarioResult, run_scenarios
from mjheli.flights.scenarios import SCENARIOS
from mjheli.physics.params import MODEL_DIR, R50, load_params

README = Path(__file__).resolve().parents[1] / "README.md"
START, END = "<!-- table-11-5 start -->", "<!-- table-11-5 end -->"
BENCH_START, BENCH_END = "<!-- bench start -->", "<!-- bench end -->"
CAMPAIGN_START, CAMPAIGN_END = "<!-- campaign start -->", "<!-- campaign end -->"
FLIGHT_ID_START, FLIGHT_ID_END = "<!-- flight-id start -->", "<!-- flight-id end -->"
POSITION_START, POSITION_END = "<!-- position start -->", "<!-- position end -->"
PAPER_START, PAPER_END = "<!-- paper start -->", "<!-- paper end -->"
PPO_START, PPO_END = "<!-- ppo start -->", "<!-- ppo end -->"
LANDING_START, LANDING_END = "<!-- landing start -->", "<!-- landing end -->"
TRIM_START, TRIM_END = "<!-- trim start -->", "<!-- trim end -->"
FAULTS_START, FAULTS_END = "<!-- faults start -->", "<!-- faults end -->"
ENVELOPE_START, ENVELOPE_END = "<!-- envelope start -->", "<!-- envelope end -->"
FIGURES = README.parent / "docs" / "figures"


def _time(result: ScenarioResult) -> str:
    """A table cell: the time to hover, or "no hover" when the flight failed or never settled
    (which of the two it is, for a flight that tumbles, changes with the machine's rounding)."""
    if result.error is not None or result.time_to_hover_s is None:
        return "no hover"
    return f"{result.time_to_hover_s:.2f} s"


def table_11_5(results: list[ScenarioResult]) -> str:
    """The markdown table: case, initial offset, time to hover per design or controller (in the
    order flown), the report's time."""
    by_case: dict[int, dict[str, ScenarioResult]] = {}
    for result in results:
        by_case.setdefault(result.case, {})[result.design] = result
    flown = list(dict.fromkeys(result.design for result in results))
    lines = ["| case | initial offset | " + " | ".join(flown) + " | report |", "|---" * (len(flown) + 3) + "|"]
    for case, designs in by_case.items():
        first = next(iter(designs.values()))
        cells = [str(case), first.initial_offset, *(_time(designs[d]) for d in flown), f"{first.report_time_s:g} s"]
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
        "vector_env": "vector environment of 1024 episodes (`mjheli/Hover-v0`), per env-step of 20 physics steps",
    }
    lines = ["| what | time | ratio to a bare step | target |", "|---|---|---|---|",
             f"| bare RK4 `mj_step` of the plant's model (best of the run) | {result['bare_mj_step_us']:.2f} us | 1 | |"]
    for name, label in labels.items():
        ratio = result[f"{name}_over_bare"]
        met = "met" if ratio <= targets[name] else "missed"
        lines.append(f"| {label} | {result[f'{name}_us']:.2f} us | {ratio:.3f} | <= {targets[name]:g}: {met} |")
    overhead = result["loop_overhead_over_physics"]
    lines.append(f"| a controller of one's own on the reference model (Python loop, {result['loop_flight_s']:.2f} s for 20 s): the "
                 f"loop's overhead over the plant's physics ({result['loop_physics_s']:.2f} s) | | {overhead:.2f} | <= "
                 f"{targets['loop']:g}: {'met' if overhead <= targets['loop'] else 'missed'} |")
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


def campaign_table(table) -> str:
    """The markdown table of a campaign's summary per design (`summary_rows`)."""
    header, *rows = summary_rows(summarise(table))
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def run_campaign_block(flights: int, out: Path, figures: Path = FIGURES) -> str:
    """Fly the default campaign with every design into `out`, write its figures to `figures`, return
    the block."""
    campaign = Campaign(flights=flights, designs=(*BASE_DESIGNS, *CONTROLLERS))
    started = time.perf_counter()
    table = run_campaign(campaign, out, progress=False)
    wall = time.perf_counter() - started
    write_figures(table, figures)
    return (campaign_table(table) + f"\n\n{flights} flights of {campaign.duration:g} s per design, {len(campaign.designs)} designs "
            f"and controllers ({', '.join(campaign.designs)}), "
            f"{campaign.sampler} seed {campaign.seed}: {wall:.0f} s of wall time on this machine ({os.cpu_count()} cores).")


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


def _script(name: str):
    """The module scripts/<name>.py (scripts/ is not a package), registered under its name so that its
    dataclasses resolve and its functions pickle into worker processes."""
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def flight_id_block(figures: Path = FIGURES, cases=tuple(SCENARIOS), duration: float = 30.0) -> str:
    """scripts/flight_id.py's comparison (as a code block), its Bode plots written to `figures`,
    and Table 11.5 flown with every design on the MuJoCo plant with models/r50-flight.toml."""
    module = _script("flight_id")
    module.bode_figures(figures)
    flight = load_params(MODEL_DIR / "r50-flight.toml")
    table = table_11_5(run_scenarios(cases=cases, plants=("mujoco",), designs=BASE_DESIGNS, duration=duration, params=flight))
    return "\n".join(["```", *module.report().splitlines(), "```", "", "Table 11.5 with models/r50-flight.toml:", "", table])


def position_block(figures: Path = FIGURES, duration: float = 60.0) -> str:
    """scripts/position_hold.py's table, and its figure of the flown squares written to `figures`."""
    module = _script("position_hold")
    flights = module.run(duration=duration)
    module.figure(flights, Path(figures) / "square.png")
    return module.table(flights)


def paper_block(figures: Path = FIGURES) -> str:
    """scripts/paper_controller.py's tables: the paper family's closed-loop modes, Table 11.5 with it on
    both plants and both control rotors, and cases 7-10 against the report's axes, drawn into `figures`."""
    module = _script("paper_controller")
    flights = module.fly_figure_cases()
    module.figure(flights, Path(figures) / "paper_cases.png")
    return "\n\n".join([module.eigenvalue_table(), module.table(module.run()), module.extremes_table(flights)])


def ppo_block() -> str:
    """The shipped policy's training, from the record scripts/train_ppo.py wrote beside it."""
    trained = json.loads(HOVER_PPO.with_suffix(".json").read_text())
    return (f"The shipped policy (`models/policies/{HOVER_PPO.name}`, registered as `ppo`): PPO on `{trained['env']}`, "
            f"{trained['timesteps']:,} steps in batches of {trained['envs']} episodes, seed {trained['seed']}, "
            f"{trained['wall_time'] / 60:.1f} min of training on this machine ({os.cpu_count()} cores); the last 100 "
            f"training episodes' mean return {trained['mean_return']:.0f}.")


def run(readme: str | Path = README, cases=tuple(SCENARIOS), duration: float = 30.0, bench: bool = False,
        campaign: int = 0, flight_id: bool = False, position: bool = False, paper: bool = False, landing: bool = False,
        trim: bool = False, faults: bool = False, envelope: bool = False) -> str:
    """Fly `cases` with every design on the MuJoCo plant, write their table into `readme` and return
    it; with `bench`, the benchmark's table too; with `campaign` flights, the campaign's; with
    `flight_id`, the comparison with the identified R-50."""
    readme = Path(readme)
    if flight_id:
        _rewrite(readme, flight_id_block(cases=cases, duration=duration), FLIGHT_ID_START, FLIGHT_ID_END)
    if position:
        _rewrite(readme, position_block(), POSITION_START, POSITION_END)
    if landing:
        _rewrite(readme, _script("landing").table(), LANDING_START, LANDING_END)
    if trim:
        _rewrite(readme, _script("trim_sweep").run(figures=FIGURES), TRIM_START, TRIM_END)
    if faults:
        module = _script("faults")
        _rewrite(readme, module.table(module.run()), FAULTS_START, FAULTS_END)
    if envelope:
        _rewrite(readme, _script("envelope_flights").table(), ENVELOPE_START, ENVELOPE_END)
    if paper:
        block = paper_block()
        _rewrite(readme, block, PAPER_START, PAPER_END)
        _rewrite(readme.parent / "docs" / "model.md", block, PAPER_START, PAPER_END)  # its section 17
    replace_block(readme.read_text(), "")  # the markers are there: check before the flights
    _rewrite(readme, ppo_block(), PPO_START, PPO_END)
    if bench:
        replace_block(readme.read_text(), "", BENCH_START, BENCH_END)
    if campaign:
        replace_block(readme.read_text(), "", CAMPAIGN_START, CAMPAIGN_END)
    table = table_11_5(run_scenarios(cases=cases, plants=("mujoco",), designs=BASE_DESIGNS, duration=duration,
                                     controllers=[make_controller(name, R50) for name in CONTROLLERS]))
    _rewrite(readme, table)
    if bench:
        module = _script("bench")
        table += "\n\n" + bench_table(module.run(), {**module.TARGETS, "campaign": module.CAMPAIGN_TARGET_S,
                                                       "loop": module.LOOP_OVERHEAD_TARGET})
        _rewrite(readme, table.split("\n\n", 1)[1], BENCH_START, BENCH_END)
    if campaign:
        with tempfile.TemporaryDirectory() as folder:
            block = run_campaign_block(campaign, Path(folder) / "campaign.parquet")
        _rewrite(readme, block, CAMPAIGN_START, CAMPAIGN_END)
        table += "\n\n" + block
    return table


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--readme", type=Path, default=README, help="the file to rewrite (default: the repository's)")
    parser.add_argument("--duration", type=duration_argument, default=30.0, help="seconds per flight (default 30)")
    parser.add_argument("--cases", type=int, nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    parser.add_argument("--bench", action="store_true", help="also run scripts/bench.py and write its table")
    parser.add_argument("--flight-id", action="store_true",
                        help="also write scripts/flight_id.py's comparison and Bode plots")
    parser.add_argument("--position", action="store_true",
                        help="also fly scripts/position_hold.py's hold and square and write their table and figure")
    parser.add_argument("--paper", action="store_true",
                        help="also fly scripts/paper_controller.py's table of the paper design and its variants, with its figure")
    parser.add_argument("--campaign", type=int, default=0, metavar="N",
                        help="also fly the default campaign with N flights per design and write its table and figures")
    parser.add_argument("--landing", action="store_true",
                        help="also fly scripts/landing.py's judged take-offs and landings and write their table")
    parser.add_argument("--trim", action="store_true",
                        help="also write scripts/trim_sweep.py's modes across airspeed, its trim curves and root locus")
    parser.add_argument("--faults", action="store_true", help="also fly scripts/faults.py's sensor faults and write their table")
    parser.add_argument("--envelope", action="store_true",
                        help="also fly scripts/envelope_flights.py's judged flights of the scheduled design and write their table")
    args = parser.parse_args(argv)
    print(run(args.readme, args.cases, args.duration, args.bench, args.campaign, args.flight_id, args.position, args.paper,
              args.landing, args.trim, args.faults, args.envelope))


if __name__ == "__main__":
    main()
