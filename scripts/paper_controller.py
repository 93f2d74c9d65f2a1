"""The report's controller as designed and as flown: Table 11.5 with the paper design and its variants.

    python scripts/paper_controller.py [--duration 30] [--figure PATH]

Flies the ten cases with `paper`, `paper-simulink` and `paper-heading` (docs/model.md section 17)
on both plants, with the report's model (models/r50.toml) and with the control rotor of the
report's Figure 7.4 (models/r50-first-order-flybar.toml), and prints the table of times to hover
beside the report's, with the cases recovered and the mean absolute difference from the report's
times over them, after each design's slowest closed-loop modes on the report's printed model and
on our linearisations. With --figure it also flies cases 7-10 on the MuJoCo plant and draws their body
velocities and Euler angles on the axes of the report's Figures 11.2-11.5, and the table then
compares the flights' extremes with those axes.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

import numpy as np

from mjheli.cli import duration_argument, figure_argument
from mjheli.control.controller import HoverController
from mjheli.control.design import make_design
from mjheli.control.linear import linearise, paper_model
from mjheli.control.loop import closed_loop_eigenvalues
from mjheli.errors import MjheliError
from mjheli.flights.flight import fly, initial_state
from mjheli.flights.scenario_table import ScenarioResult, run_scenarios
from mjheli.flights.scenarios import SCENARIOS
from mjheli.physics.params import MODEL_DIR, load_params
from mjheli.physics.state import EULER, STATE_NAMES, VELOCITY
from mjheli.plants.registry import make_plant

FAMILY = ("paper", "paper-simulink", "paper-heading")
MODELS = {"r50.toml": MODEL_DIR / "r50.toml", "r50-first-order-flybar.toml": MODEL_DIR / "r50-first-order-flybar.toml"}
PLANTS = ("mujoco", "reference")
# The axes of the report's Figures 11.2-11.5 (cases 7-10), read from their outermost tick labels:
# (velocity [m/s], Euler angles [rad]) as (lowest, highest), over 0-20 s. Matlab's automatic axes end
# on the first tick beyond the data, so each curve's extreme lies within the last tick interval.
REPORT_AXES = {
    7: ("Figure 11.2", (-3.0, 4.0), (-0.6, 0.4)),
    8: ("Figure 11.3", (-12.0, 4.0), (-0.4, 1.0)),
    9: ("Figure 11.4", (-14.0, 6.0), (-1.0, 1.4)),
    10: ("Figure 11.5", (-3.0, 1.0), (-0.15, 0.25)),
}
FIGURE_DURATION = 20.0  # s, the report's figures' time axis
FIGURE_DESIGNS = ("paper-heading", "paper-simulink")  # drawn solid and dashed
FIGURE_MODEL = "r50-first-order-flybar.toml"


def run(duration: float = 30.0) -> dict[str, list[ScenarioResult]]:
    """Every case x plant x design of FAMILY, per parameter file of MODELS."""
    return {name: run_scenarios(plants=PLANTS, designs=FAMILY, duration=duration, params=load_params(path))
            for name, path in MODELS.items()}


def _recovered(results: list[ScenarioResult]) -> list[ScenarioResult]:
    return [r for r in results if r.error is None and r.time_to_hover_s is not None]


def mean_difference(results: list[ScenarioResult]) -> float:
    """Mean |time to hover - the report's| over the recovered flights [s] (nan where none recovered)."""
    recovered = _recovered(results)
    return float(np.mean([abs(r.time_to_hover_s - r.report_time_s) for r in recovered])) if recovered else math.nan


def _time(result: ScenarioResult) -> str:
    return "no hover" if result.error is not None or result.time_to_hover_s is None else f"{result.time_to_hover_s:.2f}"


def table(flown: dict[str, list[ScenarioResult]]) -> str:
    """Markdown: per case the report's time and each file x design's, MuJoCo plant first, the
    reference model's after a slash where it differs; then the cases recovered and the mean
    absolute difference."""
    columns = [(model, design) for model in flown for design in FAMILY]
    cell: dict[tuple[str, str, str, int], ScenarioResult] = {
        (model, r.design, r.plant, r.case): r for model, results in flown.items() for r in results}
    header = ["case", "report", *(f"{design}, {model}" for model, design in columns)]
    lines = ["| " + " | ".join(header) + " |", "|---" * len(header) + "|"]

    def both(mujoco: str, reference: str) -> str:
        return mujoco if mujoco == reference else f"{mujoco} / {reference}"

    for case, scenario in SCENARIOS.items():
        cells = [both(_time(cell[(m, d, "mujoco", case)]), _time(cell[(m, d, "reference", case)])) for m, d in columns]
        lines.append(f"| {case} | {scenario.report_time_s:g} | " + " | ".join(cells) + " |")

    def per_plant(model: str, design: str, plant: str) -> list[ScenarioResult]:
        return [r for r in flown[model] if r.design == design and r.plant == plant]

    recovered = [both(*(str(len(_recovered(per_plant(m, d, p)))) for p in PLANTS)) for m, d in columns]
    lines.append("| recovered | 10 | " + " | ".join(recovered) + " |")
    differences = [both(*(f"{mean_difference(per_plant(m, d, p)):.2f}" for p in PLANTS)) for m, d in columns]
    lines.append("| mean abs. difference [s] | 0 | " + " | ".join(differences) + " |")
    return "\n".join(lines)


def _modes(eigenvalues: np.ndarray, count: int = 4) -> str:
    """The `count` slowest moving modes (z = 1 left out), a conjugate pair written once."""
    shown: list[str] = []
    for s in eigenvalues[np.abs(eigenvalues) > 1e-9]:
        if s.imag < -1e-12 or len(shown) == count:
            continue
        shown.append(f"{s.real:.3f} +- {s.imag:.3f}j" if s.imag > 1e-12 else f"{s.real:.3f}")
    return ", ".join(shown)


def eigenvalue_table() -> str:
    """Markdown: each design's slowest closed-loop modes [1/s] (`closed_loop_eigenvalues`) on the
    report's printed model (8.64)-(8.67) and on our linearisation of each file of MODELS."""
    models = {"printed (8.64)-(8.67)": paper_model(), **{name: linearise(load_params(path)) for name, path in MODELS.items()}}
    lines = ["| design | " + " | ".join(f"on {name}" for name in models) + " |", "|---" * (1 + len(models)) + "|"]
    for design in FAMILY:
        made = make_design(design)
        lines.append(f"| {design} | " + " | ".join(_modes(closed_loop_eigenvalues(made, model)) for model in models.values()) + " |")
    return "\n".join(lines)


def fly_figure_cases(duration: float = FIGURE_DURATION) -> dict[tuple[str, int], object]:
    """Cases 7-10 on the MuJoCo plant with FIGURE_MODEL, each design of FIGURE_DESIGNS: (design, case) ->
    trajectory (or the error's text)."""
    params = load_params(MODELS[FIGURE_MODEL])
    plant = make_plant("mujoco", params)
    flights = {}
    for design in FIGURE_DESIGNS:
        controller = HoverController(design, params)
        for case in REPORT_AXES:
            try:
                flights[(design, case)] = fly(plant, controller, initial_state(SCENARIOS[case].offsets, params), duration,
                                              scenario=case)
            except MjheliError as error:
                flights[(design, case)] = str(error)
    return flights


def extremes_table(flights) -> str:
    """Markdown: the report's axes per case against the flights' lowest and highest velocity and angle."""
    lines = ["| case | report's axes: velocity, angle | " + " | ".join(f"{d}: velocity, angle" for d in FIGURE_DESIGNS) + " |",
             "|---" * (2 + len(FIGURE_DESIGNS)) + "|"]
    for case, (name, velocity, angle) in REPORT_AXES.items():
        cells = []
        for design in FIGURE_DESIGNS:
            trajectory = flights[(design, case)]
            if isinstance(trajectory, str):
                cells.append("failed")
                continue
            v, a = trajectory.state[:, VELOCITY], trajectory.state[:, EULER]
            cells.append(f"{v.min():.2f} .. {v.max():.2f} m/s, {a.min():.2f} .. {a.max():.2f} rad")
        lines.append(f"| {case} ({name}) | {velocity[0]:g} .. {velocity[1]:g} m/s, {angle[0]:g} .. {angle[1]:g} rad | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines)


def figure(flights, path: str | Path) -> Path:
    """Cases 7-10: body velocities and Euler angles on the report's axes (REPORT_AXES)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    rows = list(REPORT_AXES)
    figure, axes = plt.subplots(len(rows), 2, figsize=(11, 2.6 * len(rows)), squeeze=False)
    for row, case in enumerate(rows):
        name, velocity_axis, angle_axis = REPORT_AXES[case]
        for column, (group, limits, unit) in enumerate(((VELOCITY, velocity_axis, "m/s"), (EULER, angle_axis, "rad"))):
            axis = axes[row, column]
            for design, style in zip(FIGURE_DESIGNS, ("-", "--")):
                trajectory = flights[(design, case)]
                if isinstance(trajectory, str):
                    continue
                for offset, index in enumerate(range(len(STATE_NAMES))[group]):
                    axis.plot(trajectory.time, trajectory.state[:, index], linestyle=style, color=f"C{offset}",
                              linewidth=1.4 if style == "-" else 1.0, label=f"{STATE_NAMES[index]} ({design})")
            axis.set_ylim(*limits)
            axis.set_xlim(0.0, FIGURE_DURATION)
            axis.set_ylabel(f"{'velocity' if column == 0 else 'angle'} [{unit}]")
            axis.set_title(f"case {case}: {SCENARIOS[case].description}; axes of the report's {name}", fontsize=8)
            axis.grid(True, alpha=0.3)
            if row == 0:
                axis.legend(fontsize=6, ncol=2, loc="upper right")
    for axis in axes[-1]:
        axis.set_xlabel("time [s]")
    figure.suptitle(f"MuJoCo plant, {FIGURE_MODEL}: solid {FIGURE_DESIGNS[0]}, dashed {FIGURE_DESIGNS[1]}", fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    plt.close(figure)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=duration_argument, default=30.0, help="seconds per case (default 30)")
    parser.add_argument("--figure", type=figure_argument, metavar="PATH.png",
                        help="also fly cases 7-10 and draw them on the report's axes into this file")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        print(eigenvalue_table())
        print()
        print(table(run(args.duration)))
        if args.figure is not None:
            flights = fly_figure_cases()
            print()
            print(extremes_table(flights))
            print(figure(flights, args.figure))
    except MjheliError as error:
        sys.exit(f"paper_controller.py: {error}")
    except KeyboardInterrupt:
        print("paper_controller.py: interrupted; nothing written", file=sys.stderr)
        raise SystemExit(130) from None


if __name__ == "__main__":
    main()
