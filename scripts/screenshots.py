"""Screenshots of the rerun viewer as a person sees it, for the README: the default flight and a hold in wind.

    python scripts/screenshots.py --tool PATH/rrd-screenshot [--out docs/figures] [--wait 20]

`--tool` is a screenshot tool called as `TOOL FILE.rrd OUT.png WAIT X,Y ...`: it opens the
recording in the viewer that rerun-sdk ships, under a virtual display, clicks each X,Y (2 s apart)
and saves the 1920x1080 screen. mjheli does not ship one (it needs Xvfb, xdotool, ImageMagick and a
software Vulkan driver). The script flies `mjheli fly` (case 8, 20 s, still air) and a 30 s hold on
models/r50-flight.toml in an 8 m/s wind with turbulence, RTK sensors and servos, records both, and
writes recording_states.png and recording_3d.png (the default flight's states tab and its 3D view
enlarged) and recording_hold.png and recording_hold_conditions.png (the hold's states tab with its
view from above, and its conditions tab). The click positions are those of today's layout in that
window; after a change of the layout, look at the images.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from mjheli import cli
from mjheli.physics.params import MODEL_DIR

FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"
# Where today's layout puts what is clicked, in the tool's 1920x1080 window: a tab label is clicked
# three times (the first shows the tab; the viewer draws a newly shown plot fully only after
# further input); the 3D view's maximise button enlarges it.
TABS = {"states": (807, 50), "conditions": (1118, 50)}
MAXIMISE_3D = (749, 456)
HOLD = ["--wind", "8,0,0", "--turbulence", "--sensors", "rtk", "--servos", "--params", str(MODEL_DIR / "r50-flight.toml"),
        "--duration", "30", "--hold"]


def _clicks(*points: tuple[int, int]) -> list[str]:
    return [f"{x},{y}" for x, y in points]


def _tab(name: str) -> list[str]:
    return _clicks(*[TABS[name]] * 3)


SHOTS = {  # recording -> {picture: clicks}
    "default": {"recording_states.png": _tab("states"), "recording_3d.png": _tab("states") + _clicks(MAXIMISE_3D)},
    "hold": {"recording_hold.png": _tab("states"), "recording_hold_conditions.png": _tab("conditions")},
}


def take(tool: Path, out: Path, wait: float) -> list[Path]:
    """Fly and record both flights into a temporary folder and take the SHOTS into `out`."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    with tempfile.TemporaryDirectory() as folder:
        for flight, extra in (("default", []), ("hold", HOLD)):
            recording = Path(folder) / f"{flight}.rrd"
            if cli.main(["fly", "--save", str(recording), *extra]) != 0:
                raise SystemExit(f"screenshots.py: the {flight} flight failed; nothing more taken")
            for picture, clicks in SHOTS[flight].items():
                done = subprocess.run([str(tool), str(recording), str(out / picture), f"{wait:g}", *clicks],
                                      capture_output=True, text=True, check=False)
                if done.returncode != 0:
                    raise SystemExit(f"screenshots.py: {tool} failed on {picture}: {(done.stdout + done.stderr).strip()[-300:]}")
                written.append(out / picture)
    return written


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tool", type=Path, required=True, help="the screenshot tool (see the module's docstring)")
    parser.add_argument("--out", type=Path, default=FIGURES, help="where the pictures go (default docs/figures)")
    parser.add_argument("--wait", type=float, default=20.0, help="seconds the viewer gets to load before the clicks (default 20)")
    args = parser.parse_args(argv)
    if not args.tool.is_file():
        parser.error(f"--tool {args.tool}: no such file")
    if not args.wait > 0:
        parser.error(f"--wait must be a positive number of seconds, got {args.wait:g}")
    for path in take(args.tool, args.out, args.wait):
        print(path)


if __name__ == "__main__":
    sys.exit(main())
