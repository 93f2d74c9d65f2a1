"""README.md's table of Table 11.5 times, regenerated from the program's own output.

    python scripts/readme_tables.py [--readme README.md] [--duration 30] [--cases 1 2 ...]

Flies the cases with both designs on the MuJoCo plant (`mjheli.scenario_table.run_scenarios`,
about 40 s for all ten) and rewrites what lies between the lines `<!-- table-11-5 start -->` and
`<!-- table-11-5 end -->` of the README; the rest of the file is left as it is. So the times the
README shows are the ones the code gives, not ones typed in.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mjheli.cli import duration_argument
from mjheli.scenario_table import ScenarioResult, run_scenarios
from mjheli.scenarios import SCENARIOS

README = Path(__file__).resolve().parents[1] / "README.md"
START, END = "<!-- table-11-5 start -->", "<!-- table-11-5 end -->"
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


def replace_block(text: str, block: str) -> str:
    """`text` with the lines between the START and END markers replaced by `block`."""
    start, end = text.find(START), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"the README has no {START} ... {END} block")
    head = text[: start + len(START)]
    return f"{head}\n{block}\n{text[end:]}"


def run(readme: str | Path = README, cases=tuple(SCENARIOS), duration: float = 30.0) -> str:
    """Fly `cases` with both designs on the MuJoCo plant, write their table into `readme` and return it."""
    readme = Path(readme)
    text = readme.read_text()
    replace_block(text, "")  # the markers are there: check before the flights
    table = table_11_5(run_scenarios(cases=cases, plants=("mujoco",), designs=DESIGNS, duration=duration))
    readme.write_text(replace_block(text, table))
    return table


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--readme", type=Path, default=README, help="the file to rewrite (default: the repository's)")
    parser.add_argument("--duration", type=duration_argument, default=30.0, help="seconds per flight (default 30)")
    parser.add_argument("--cases", type=int, nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    args = parser.parse_args(argv)
    print(run(args.readme, args.cases, args.duration))


if __name__ == "__main__":
    main()
