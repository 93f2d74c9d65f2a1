"""Any controller on our helicopter (mjheli.control.interface): a controller of one's own that wraps
a built-in design flies as the design does; a faulty one ends its flight naming itself and the time."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mjheli.control.controller import HoverController
from mjheli.control.interface import OBSERVATION_NAMES, Controller, controller_name
from mjheli.errors import ControllerError, InputError
from mjheli.flights.flight import SCENARIOS, fly, initial_state, time_to_hover
from mjheli.physics.params import R50
from mjheli.physics.state import STATE_NAMES
from mjheli.plants.registry import make_plant


class Wrapped:
    """What a user writes from the README: a controller that asks a built-in design."""

    sample_time = 0.02

    def __init__(self, params=R50, design="derived"):
        self.inner = HoverController(design, params)
        self.name = f"wrapped {design}"

    def reset(self):
        self.inner.reset()

    def update(self, t, observation):
        return self.inner.update(t, observation)


def test_the_observation_is_the_states_first_twelve():
    assert OBSERVATION_NAMES == ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
    assert STATE_NAMES[:12] == OBSERVATION_NAMES


def test_the_built_in_designs_are_controllers():
    controller = HoverController("derived")
    assert isinstance(controller, Controller) and controller.sample_time == 0.02 and controller_name(controller) == "derived"


@pytest.mark.parametrize("plant", ["mujoco", "reference"])
def test_a_wrapped_design_flies_exactly_as_the_design(plant):
    """The Python loop with the wrapper against the design's own path (compiled on the reference
    model): the same states, commands and time to hover, case 8 over 6 s."""
    start = initial_state(SCENARIOS[8].offsets)
    ours = fly(make_plant(plant), Wrapped(), start, 6.0, scenario=8)
    builtin = fly(make_plant(plant), HoverController("derived"), start, 6.0, scenario=8)
    np.testing.assert_allclose(ours.state, builtin.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours.commanded, builtin.commanded, rtol=0, atol=1e-12)
    assert ours.design == "wrapped derived" and ours.estimate.shape == (len(ours.time), 0)
    assert time_to_hover(ours) == time_to_hover(builtin)


class Faulty:
    sample_time = 0.02
    name = "faulty"

    def __init__(self, answer, at=0.1):
        self.answer, self.at = answer, at

    def reset(self):
        pass

    def update(self, t, observation):
        if t >= self.at - 1e-9:
            if isinstance(self.answer, Exception):
                raise self.answer
            return self.answer
        return R50.input_limits.mean(axis=1)


@pytest.mark.parametrize("answer, message", [
    (ZeroDivisionError("division by zero"), "controller faulty raised ZeroDivisionError at t = 0.10 s: division by zero"),
    (np.zeros(3), r"controller faulty returned shape \(3,\) at t = 0.10 s"),
    ([0.0, 0.0, math.nan, 0.0], "controller faulty returned a non-finite input at t = 0.10 s: u_col = nan"),
    ("up", "controller faulty returned 'up' at t = 0.10 s, not numbers"),
])
def test_a_faulty_controller_ends_the_flight_naming_itself_and_the_time(answer, message):
    with pytest.raises(ControllerError, match=message) as raised:
        fly(make_plant("reference"), Faulty(answer), initial_state({}), 1.0)
    assert raised.value.time == pytest.approx(0.1) and raised.value.controller == "faulty"
    assert len(str(raised.value).splitlines()) == 1


class NoReset:
    sample_time = 0.02

    def update(self, t, observation):
        return np.zeros(4)


@pytest.mark.parametrize("controller, message", [
    (NoReset(), "controller NoReset lacks reset"),
    (type("Odd", (Wrapped,), {"sample_time": 0.0015})(), "sample_time 0.0015: it must be a positive whole number"),
    (type("Zero", (Wrapped,), {"sample_time": 0.0})(), "sample_time 0.0"),
])
def test_what_is_not_a_controller_is_refused_before_it_flies(controller, message):
    with pytest.raises(InputError, match=message):
        fly(make_plant("reference"), controller, initial_state({}), 1.0)


def test_its_commands_are_clipped_to_the_limits_and_recorded_as_asked():
    too_much = R50.input_limits[:, 1] + 1.0
    flight = fly(make_plant("reference"), Faulty(too_much, at=0.0), initial_state({}), 0.2)
    np.testing.assert_array_equal(flight.commanded, np.tile(too_much, (len(flight.time), 1)))
    np.testing.assert_array_equal(flight.applied, np.tile(R50.input_limits[:, 1], (len(flight.time), 1)))


def test_in_real_conditions_a_wrapped_design_flies_as_the_design():
    """A mission in a 6 m/s wind through the servos, ideal sensors: the wrapper is given the true
    state's observation and flies the same flight as the built-in design."""
    from mjheli.conditions.flight_conditions import Conditions, Servos, Wind
    from mjheli.flights.mission import fly_mission

    conditions = Conditions(wind=Wind(north=6.0), servos=Servos())
    start = initial_state({"u": 1.0})
    ours = fly_mission(make_plant("reference"), Wrapped(), start, 2.0, conditions=conditions)
    builtin = fly_mission(make_plant("reference"), HoverController("derived"), start, 2.0, conditions=conditions)
    np.testing.assert_array_equal(ours.state, builtin.state)
    np.testing.assert_array_equal(ours.mission.servo, builtin.mission.servo)
    assert ours.design == "wrapped derived" and ours.estimate.shape == (len(ours.time), 0)


def test_in_real_conditions_a_controller_of_ones_own_is_given_no_path():
    from mjheli.control.guidance import Waypoints
    from mjheli.flights.mission import fly_mission

    with pytest.raises(InputError, match="controller wrapped derived is given the observation, not the path"):
        fly_mission(make_plant("reference"), Wrapped(), initial_state({}), 1.0, waypoints=Waypoints.hold((0.0, 0.0, 0.0)))


README = Path(__file__).resolve().parents[1] / "README.md"
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "my_controller.py"


def _readme_example() -> str:
    """The README's example controller: the python block of its section on controllers."""
    text = README.read_text().split("## Your controller on our helicopter", 1)[1]
    return text.split("```python\n", 1)[1].split("```", 1)[0]


def test_the_readmes_example_is_the_example_file():
    assert _readme_example() in EXAMPLE.read_text()


MINE = _readme_example()


def test_the_commands_fly_a_controller_from_a_file_as_the_design_it_wraps(tmp_path, capsys):
    from mjheli import cli

    path = tmp_path / "mine.py"
    path.write_text(MINE)
    assert cli.main(["fly", "--controller", f"{path}:Mine", "--headless", "--duration", "8"]) == 0
    flown = capsys.readouterr().out
    assert cli.main(["fly", "--headless", "--duration", "8"]) == 0
    builtin = capsys.readouterr().out
    assert "controller mine" in flown and flown.splitlines()[2] == builtin.splitlines()[2]  # the time to hover
    assert cli.main(["scenarios", "--controller", f"{path}:Mine", "--design", "derived", "--cases", "10", "--plant", "reference",
                     "--json"]) == 0
    import json

    derived, mine = json.loads(capsys.readouterr().out)
    assert mine["design"] == "mine" and mine["time_to_hover_s"] == derived["time_to_hover_s"]


@pytest.mark.parametrize("spec, message", [
    ("nothing", "controller 'nothing': expected a registered name"),
    ("{dir}/mine.py:Nope", "has no class or factory 'Nope'"),
    ("{dir}/absent.py:Mine", "no file"),
    ("no_such_module_xyz:Mine", "no_such_module_xyz cannot be loaded: ModuleNotFoundError"),
    ("{dir}/mine.py:Mine --design paper", "not allowed with argument --controller"),
])
def test_a_controller_that_cannot_be_made_is_refused_in_one_line_with_exit_2(tmp_path, capsys, spec, message):
    from mjheli import cli

    (tmp_path / "mine.py").write_text(MINE)
    with pytest.raises(SystemExit) as raised:
        cli.main(["fly", "--headless", "--controller", *spec.format(dir=tmp_path).split()])
    err = capsys.readouterr().err
    assert raised.value.code == 2 and message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_a_campaign_flies_a_controller_of_ones_own_beside_the_design_it_wraps(tmp_path):
    """Same starts, same times to hover; the metadata names the controller."""
    import json

    import pyarrow.parquet as pq

    from mjheli.campaigns.campaign import Campaign, run_campaign

    path = tmp_path / "mine.py"
    path.write_text(MINE)
    spec = f"{path}:Mine"
    table = run_campaign(Campaign(flights=12, duration=6.0, designs=("derived", spec), cross_check=0.0), tmp_path / "c.parquet",
                         progress=False)
    rows = table.to_pydict()
    by_design = {name: [t for t, d in zip(rows["time_to_hover"], rows["design"]) if d == name] for name in ("derived", spec)}
    assert len(by_design[spec]) == 12 and by_design[spec] == by_design["derived"]
    metadata = pq.read_metadata(tmp_path / "c.parquet").metadata
    assert spec in json.dumps({k.decode(): v.decode() for k, v in metadata.items()})


FAULTY = '''
class Broken:
    sample_time = 0.02
    name = "broken"

    def __init__(self, params):
        pass

    def reset(self):
        pass

    def update(self, t, observation):
        if t >= 0.5:
            raise RuntimeError("sensor lost")
        return [0.0, 0.0, 0.1026, 0.0]
'''


def test_a_campaign_records_a_failing_controller_as_its_own_outcome_and_flies_on(tmp_path):
    from mjheli.campaigns.campaign import Campaign, run_campaign

    (tmp_path / "broken.py").write_text(FAULTY)
    spec = f"{tmp_path / 'broken.py'}:Broken"
    table = run_campaign(Campaign(flights=4, duration=2.0, designs=("derived", spec), cross_check=0.0), tmp_path / "c.parquet",
                         progress=False).to_pydict()
    mine = [(o, r, t) for o, r, t, d in zip(table["outcome"], table["reason"], table["failed_at"], table["design"]) if d == spec]
    assert len(mine) == 4 and all(o == "controller" and "at t = 0.50 s" in r and t == pytest.approx(0.5) for o, r, t in mine)
    assert all(o != "controller" for o, d in zip(table["outcome"], table["design"]) if d == "derived")
