"""The viewer's layout of a flight recording: the units of what is plotted, the colours that tell
the plants apart, and the blueprint built from the panels that `Layout` was told of as the
signals were logged, so that no tab or panel is created without data under it.

Styles (issue 22): the same hue per series index in every panel (u, v, w and their differences
alike); the flight's plant a line, a replay dots of the same hue, lighter, every DOT_EVERY samples,
so that both stay visible where they agree to 1e-5 (the replay is logged at every sample too, not
shown, and the differences are plotted at every sample);
inputs applied in blue, commanded in orange, limits grey. Legends are hidden (in a short panel
they covered the data): each panel's title names its unit and which colour is which series.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mjheli.physics.params import Params
from mjheli.physics.state import (
    BETA_1C,
    BETA_1S,
    BETA_CR1C,
    BETA_CR1C_DOT,
    BETA_CR1S,
    BETA_CR1S_DOT,
    EULER,
    POSITION,
    R_FB,
    RATES,
    VELOCITY,
)

# Each quantity of the state: (panel title, state indices, unit); STATE_NAMES' comments give the units.
QUANTITIES = {
    "position": ("position", POSITION, "m"),
    "velocity": ("velocity", VELOCITY, "m/s"),
    "attitude": ("attitude", EULER, "rad"),
    "rates": ("rates", RATES, "rad/s"),
    "control_rotor_flap": ("control-rotor flapping", slice(BETA_CR1S, BETA_CR1C + 1), "rad"),
    "control_rotor_flap_rate": ("control-rotor flap rates", slice(BETA_CR1S_DOT, BETA_CR1C_DOT + 1), "rad/s"),
    "main_rotor_flap": ("main-rotor flapping", slice(BETA_1S, BETA_1C + 1), "rad"),
    "yaw_gyro": ("yaw-rate gyro", slice(R_FB, R_FB + 1), "rad"),
}
STATE_TAB = tuple(QUANTITIES)[:6]  # the states tab; the main rotor's flapping is the rotor tab's, r_fb the estimate's at most
HUES = ((228, 26, 28), (55, 126, 184), (77, 175, 74), (152, 78, 163))  # ColorBrewer Set1: one per series index
HUE_NAMES = ("red", "blue", "green", "purple")
TINT = 0.55  # a replay's colour: this share of the way from its hue to white
APPLIED_COLOR, COMMANDED_COLOR, LIMIT_COLOR = (55, 126, 184), (255, 127, 0), (128, 128, 128)
FLIGHT_WIDTH, REPLAY_WIDTH, SERIES_WIDTH = 2.0, 1.0, 1.5
DOT_EVERY, DOT_SIZE = 10, 3.0  # a replay's dots: one per 0.2 s at the controller's 20 ms, radius in points
TABS = ("states", "inputs", "rotor", "controller", "ground", "conditions", "navigation")  # in this order, those with panels
COMMANDED_MARGIN = 1.0  # commanded inputs are shown clipped to the limits widened by this many ranges each way
LEGEND = rrb.PlotLegend(visible=False)
TIME_MARGIN = 0.05  # the time axis runs this share past the flight's end, so that its last label shows


def tint(color: tuple[int, int, int]) -> tuple[int, int, int]:
    """`color` lightened towards white by TINT: the replay's shade of a flight's hue."""
    return tuple(round(c + (255 - c) * TINT) for c in color)


def series_key(names, pair: str = "") -> str:
    """What a panel's title says of its series: each name with its colour (HUES), then `pair`
    (which of two sources is the line and which the dots or the lighter line)."""
    colours = ", ".join(f"{name} {colour}" for name, colour in zip(names, HUE_NAMES)) if len(names) <= len(HUE_NAMES) else ""
    return "; ".join(part for part in (colours, pair) if part)


def input_units(params: Params) -> tuple[str, str, str, str]:
    """Units of u_lat, u_long, u_col, u_ped: the pedal is a force [N], or a blade-element tail
    rotor's pitch [rad] (`Params.blade_element_tail_rotor`, the parameter file's pedal unit)."""
    return "rad", "rad", "rad", "rad" if params.blade_element_tail_rotor else "N"


@dataclasses.dataclass(frozen=True)
class Panel:
    """One time-series panel: the entities under `origin` but `hidden`, titled with its unit."""

    origin: str
    name: str
    hidden: tuple[str, ...] = ()


class Layout:
    """The tabs of panels of a recording, each a grid of columns in the order first told of; a panel told of
    `below` another panel is stacked under it (a difference under what it compares)."""

    def __init__(self) -> None:
        self.tabs: dict[str, dict[str, list[Panel]]] = {}
        self.hold = False  # a hold was flown: its path seen from above gets a view (entity "hold")
        self.ground: float | None = None  # MuJoCo world z [m] of a ground flown over: the 3D view's grid lies on it

    def add(self, tab: str, origin: str, name: str, unit: str, *, key: str = "", below: str | None = None,
            hidden: tuple[str, ...] = ()) -> None:
        """A panel titled "name [unit]: key" (`series_key`) showing the entities under `origin` but
        `hidden`; a panel told of twice keeps its first title and hides what either call hides."""
        if tab not in TABS:
            raise ValueError(f"unknown tab {tab!r}: the tabs are {', '.join(TABS)}")
        columns = self.tabs.setdefault(tab, {})
        column = columns.setdefault(below or origin, [])
        for i, panel in enumerate(column):
            if panel.origin == origin:
                column[i] = dataclasses.replace(panel, hidden=(*panel.hidden, *(h for h in hidden if h not in panel.hidden)))
                return
        column.append(Panel(origin, f"{name} [{unit}]" + (f": {key}" if key else ""), hidden))

    @property
    def panels(self) -> list[Panel]:
        return [panel for columns in self.tabs.values() for column in columns.values() for panel in column]


def eye(points: np.ndarray) -> rrb.EyeControls3D:
    """An orbiting camera on the centre of `points` (MuJoCo world, m), from the south-west and
    above, far enough to hold their bounding box and a helicopter's size around it."""
    low, high = points.min(axis=0), points.max(axis=0)
    centre, radius = (low + high) / 2.0, max(float(np.linalg.norm(high - low)) / 2.0, 3.0)
    direction = np.array([-1.0, -1.2, 0.8]) / np.linalg.norm([-1.0, -1.2, 0.8])
    return rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=centre + 2.5 * radius * direction, look_target=centre,
                             eye_up=[0.0, 0.0, 1.0])


def stacked(count: int) -> list[tuple[int, int]]:
    """How `count` panels (or stacks of a quantity and its difference) fill a tab: one column up to
    3, two up to 8, then three; (start, stop) of each column, the first ones longer by one where
    they do not divide evenly, so that no cell of the tab is left empty (as a grid's last row was)."""
    columns = 1 if count <= 3 else 2 if count <= 8 else 3
    sizes = [count // columns + (i < count % columns) for i in range(columns)]
    ends = np.cumsum([0, *sizes])
    return [(int(start), int(stop)) for start, stop in itertools.pairwise(ends)]


def _grid(ground: float | None) -> rrb.archetypes.LineGrid3D | None:
    """The 3D view's grid on the ground at world z `ground` [m], or the viewer's own (at z = 0) without a ground."""
    return None if ground is None else rrb.archetypes.LineGrid3D(plane=rr.components.Plane3D((0.0, 0.0, 1.0), ground))


def blueprint(layout: Layout, camera: rrb.EyeControls3D, events: bool, duration: float) -> rrb.Blueprint:
    """The description above the 3D view (and the events, if any) beside the tabs of `layout`; every
    time axis shows 0 to `duration` [s] and a margin, and they zoom together."""
    end = rr.TimeRangeBoundary.absolute(seconds=duration * (1.0 + TIME_MARGIN))
    axis = rrb.archetypes.TimeAxis(view_range=rr.TimeRange(start=rr.TimeRangeBoundary.absolute(seconds=0.0), end=end))

    def view(panel: Panel) -> rrb.TimeSeriesView:
        contents = ["$origin/**", *(f"- {entity}" for entity in panel.hidden)]
        return rrb.TimeSeriesView(origin=panel.origin, name=panel.name, contents=contents, plot_legend=LEGEND, axis_x=axis)

    def column(panels: list[Panel]):
        return view(panels[0]) if len(panels) == 1 else rrb.Vertical(*map(view, panels), row_shares=[3] + [2] * (len(panels) - 1))

    def arranged(tab: str):
        cells = [column(panels) for panels in layout.tabs[tab].values()]
        stacks = stacked(len(cells))
        if len(stacks) == 1:
            return rrb.Vertical(*cells, name=tab)
        return rrb.Horizontal(*(rrb.Vertical(*cells[start:stop]) for start, stop in stacks), name=tab)

    tabs = [arranged(tab) for tab in TABS if tab in layout.tabs]
    left = [rrb.TextDocumentView(origin="description", name="description"),
            rrb.Spatial3DView(origin="world", name="3D", eye_controls=camera, line_grid=_grid(layout.ground))]
    shares = [2, 3]
    if layout.hold:
        left.append(rrb.Spatial2DView(origin="hold", name="hold, from above: true path, north up [m]"))
        shares.append(3)
    if events:
        left.append(rrb.TextLogView(origin="events", name="events"))
        shares.append(1)
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(*left, row_shares=shares), rrb.Tabs(*tabs), column_shares=[2, 3]),
        collapse_panels=True,
    )
