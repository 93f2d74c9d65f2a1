"""Figures like the report's 11.2-11.5 for every Table 11.5 case, both designs overlaid.

    python scripts/figures.py OUT_DIR [--cases 1 2 ...] [--duration 30] [--plant mujoco]

Writes case<N>_velocity.png, case<N>_attitude.png, case<N>_cyclic_collective.png and
case<N>_pedal.png per case; the input panels draw each input's saturation limits (the parameter
file's, `Params.input_limits`) as dashed lines. Needs matplotlib: pip install ".[figures]" (the test extra has it too).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mjheli.cli import duration_argument
from mjheli.control.controller import HoverController
from mjheli.control.design import BASE_DESIGNS
from mjheli.errors import MjheliError
from mjheli.flights.flight import SCENARIOS, checked_duration, fly, initial_state, make_plant
from mjheli.physics.state import EULER, INPUT_NAMES, STATE_NAMES, VELOCITY
from mjheli.plants.registry import PLANTS

LINE_STYLES = ("-", "--", "-.", ":")  # one per design, in the order of BASE_DESIGNS
PANELS = {  # file suffix -> (title, [(label, column getter)], unit)
    "velocity": ("Body velocities (Figure 11.2)", [(STATE_NAMES[i], ("state", i)) for i in range(16)[VELOCITY]], "m/s"),
    "attitude": ("Euler angles (Figure 11.3)", [(STATE_NAMES[i], ("state", i)) for i in range(16)[EULER]], "rad"),
    "cyclic_collective": ("Cyclic and collective (Figure 11.4)", [(INPUT_NAMES[j], ("applied", j)) for j in range(3)], "rad"),
    "pedal": ("Pedal (Figure 11.5)", [(INPUT_NAMES[3], ("applied", 3))], "N"),
}


def run(out_dir, cases=tuple(SCENARIOS), duration: float = 30.0, plant: str = "mujoco") -> list[Path]:
    """Fly each case with both designs on `plant` and write the four figures; returns the paths."""
    checked_duration(duration)  # before any figure is written
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    controllers = {design: HoverController(design) for design in BASE_DESIGNS}
    simulator = make_plant(plant)
    written = []
    for case in cases:
        scenario = SCENARIOS[case]
        flights, failures = {}, {}
        for design, controller in controllers.items():
            try:
                flights[design] = fly(simulator, controller, initial_state(scenario.offsets), duration, scenario=case)
            except MjheliError as error:  # a diverged or singular flight
                failures[design] = str(error)
        for suffix, (title, columns, unit) in PANELS.items():
            figure, axes = plt.subplots(len(columns), 1, sharex=True, figsize=(8, 1.8 * len(columns) + 1), squeeze=False)
            for axis, (label, (field, index)) in zip(axes[:, 0], columns):
                for design, trajectory in flights.items():
                    style = LINE_STYLES[BASE_DESIGNS.index(design) % len(LINE_STYLES)]
                    axis.plot(trajectory.time, getattr(trajectory, field)[:, index], label=design, linestyle=style)
                if field == "applied":  # the controller saturates its commands there
                    for bound, legend in zip(simulator.params.input_limits[index], ("saturation", None)):
                        axis.axhline(bound, color="0.3", linestyle="--", linewidth=0.8, label=legend)
                axis.set_ylabel(f"{label} [{unit}]")
                axis.grid(True, alpha=0.3)
            axes[0, 0].legend(loc="upper right")
            axes[-1, 0].set_xlabel("time [s]")
            note = "; ".join(f"{design} failed: {message[:80]}" for design, message in failures.items())
            figure.suptitle(f"Case {case}: {scenario.description} ({plant}) - {title}" + (f"\n{note}" if note else ""), fontsize=9)
            figure.tight_layout()
            path = out_dir / f"case{case}_{suffix}.png"
            figure.savefig(path, dpi=100)
            plt.close(figure)
            written.append(path)
    return written


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--cases", type=int, nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    parser.add_argument("--duration", type=duration_argument, default=30.0, help="seconds per flight (default 30)")
    parser.add_argument("--plant", choices=tuple(PLANTS), default="mujoco")
    args = parser.parse_args(argv)
    for path in run(args.out_dir, args.cases, args.duration, args.plant):
        print(path)


if __name__ == "__main__":
    main()
