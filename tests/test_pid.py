"""The cascaded PID (mjheli.control.pid): its signs against the linearisation, its loop pieces in
closed form, and its recoveries of Table 11.5."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from mjheli.control.interface import Controller
from mjheli.control.linear import linearise
from mjheli.control.pid import PID, CascadedPID, LoopGains, PIDTuning, pid_controller, sqrt_controller
from mjheli.control.trim import trim
from mjheli.errors import EulerSingularityError
from mjheli.flights.flight import SCENARIOS, fly, initial_state, time_to_hover
from mjheli.physics.params import R50
from mjheli.plants.registry import make_plant

DT = 0.02  # s


def hover_observation(**offsets) -> np.ndarray:
    """The hover trim's observation (x ... r) with `offsets` added by name."""
    names = ("x", "y", "z", "u", "v", "w", "phi", "theta", "psi", "p", "q", "r")
    observation = trim(R50).state[:12].copy()
    for name, value in offsets.items():
        observation[names.index(name)] += value
    return observation


def test_the_signs_the_controller_assumes_are_those_of_the_linearisation():
    """B of the hover linearisation: +u_lat -> +p', +u_long -> +q', +u_col -> -w' (up), +u_ped -> +r'."""
    model = linearise(R50)
    B = model.B
    assert B[model.index("p"), 0] > 1.0 and B[model.index("q"), 1] > 1.0
    assert B[model.index("w"), 2] < -100.0 and B[model.index("r"), 3] > 0.1
    # and the controller answers a positive p, q, w or r with the input whose acceleration opposes it
    controller = pid_controller(R50)
    trim_inputs = trim(R50).inputs
    for name, column in (("p", 0), ("q", 1), ("w", 2), ("r", 3)):
        controller.reset()
        change = controller.update(0.0, hover_observation(**{name: 0.1}))[column] - trim_inputs[column]
        assert change * B[model.index(name), column] < 0.0, name


def test_at_hover_trim_it_commands_the_trim_inputs():
    controller = pid_controller(R50)
    np.testing.assert_allclose(controller.update(0.0, hover_observation()), trim(R50).inputs, rtol=0, atol=1e-12)
    assert isinstance(controller, Controller) and controller.sample_time == DT and controller.name == "pid"


def test_the_pid_in_closed_form_with_its_feed_forward():
    """output = ff wanted + kp e + ki sum(e dt) + kd (e - e_last) / dt, sample by sample."""
    gains = LoopGains(kp=2.0, ki=3.0, kd=0.5, ff=0.7)
    loop = PID(gains, -10.0, 10.0, DT)
    assert loop.step(0.1, wanted=0.4) == pytest.approx(0.7 * 0.4 + 2.0 * 0.1)  # no integral yet, no derivative
    assert loop.step(0.3, wanted=0.0) == pytest.approx(2.0 * 0.3 + 3.0 * 0.1 * DT + 0.5 * (0.3 - 0.1) / DT)
    assert loop.integral == pytest.approx(3.0 * (0.1 + 0.3) * DT)


def test_the_integrator_does_not_grow_while_the_output_is_saturated_and_is_clamped():
    loop = PID(LoopGains(kp=1.0, ki=10.0, i_max=0.3), -0.5, 0.5, DT)
    for _ in range(50):  # error 1 pushes the output (>= kp * 1 = 1) beyond the upper 0.5 from the first sample
        loop.step(1.0)
    assert loop.integral == 0.0
    loop.step(-0.2)  # an error that brings the output back inside integrates at once
    assert loop.integral == pytest.approx(-10.0 * 0.2 * DT)
    loop.step(-1.0)  # and one that saturates the other side (output -1 < -0.5) stops it again
    assert loop.integral == pytest.approx(-10.0 * 0.2 * DT)
    inside = PID(LoopGains(kp=0.0, ki=10.0, i_max=0.3), -5.0, 5.0, DT)
    for _ in range(100):  # unsaturated: 100 * 10 * 0.02 = 20 is clamped to i_max
        inside.step(1.0)
    assert inside.integral == 0.3


def test_reset_clears_every_integrator_and_derivative_memory():
    controller = pid_controller(R50)
    fresh = controller.update(0.0, hover_observation(u=2.0, w=1.0, phi=0.3, r=0.2))
    for _ in range(20):
        controller.update(0.0, hover_observation(u=2.0, w=1.0, phi=0.3, r=0.2))
    assert any(loop.integral != 0.0 for loop in controller.loops)
    controller.reset()
    assert all(loop.integral == 0.0 and loop.last_error is None for loop in controller.loops)
    np.testing.assert_array_equal(controller.update(0.0, hover_observation(u=2.0, w=1.0, phi=0.3, r=0.2)), fresh)


def test_sqrt_controller_is_linear_near_zero_then_the_stopping_rate_then_limited():
    p, a = 2.0, 4.0  # linear up to a / p^2 = 1 rad
    assert sqrt_controller(0.5, p, a, 10.0) == pytest.approx(1.0)
    assert sqrt_controller(-3.0, p, a, 10.0) == pytest.approx(-math.sqrt(2.0 * a * (3.0 - 0.5)))
    assert sqrt_controller(1.0 + 1e-9, p, a, 10.0) == pytest.approx(p * 1.0, rel=1e-6)  # continuous at the joint
    assert sqrt_controller(100.0, p, a, 2.0) == 2.0


def test_the_module_holds_the_gains_the_tuning_script_finds_with_their_margins():
    """scripts/tune_pid.py's procedure on models/r50.toml gives PIDTuning's defaults; each loop keeps
    >= 45 deg of phase margin with the 20 ms hold, crossing within 10 % of its target."""
    spec = importlib.util.spec_from_file_location("tune_pid", Path(__file__).resolve().parents[1] / "scripts" / "tune_pid.py")
    tune_pid = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tune_pid)
    assert tune_pid.tuned(R50) == PIDTuning()
    for loop, (phase, crossover) in tune_pid.phase_margins(PIDTuning(), R50).items():
        assert phase >= 45.0, loop
        assert crossover == pytest.approx(tune_pid.LOOPS[loop][2], rel=0.1), loop


def test_it_flies_case_10_to_hover_on_the_reference_plant():
    trajectory = fly(make_plant("reference", R50), CascadedPID(R50), initial_state(SCENARIOS[10].offsets, R50), 6.0)
    assert time_to_hover(trajectory) <= 3.0  # 2.26 s when tuned


@pytest.mark.slow
@pytest.mark.parametrize("plant_name", ["reference", "mujoco"])
def test_it_recovers_table_11_5(plant_name):
    """Every case on MuJoCo; every case but 5 (theta = pi/2, an Euler singularity) on the reference plant;
    each within 18 s, the report's longest time (case 5, Table 11.5); tuned: 2.2-16.7 s."""
    recovered = 0
    for case, scenario in SCENARIOS.items():
        plant = make_plant(plant_name, R50)
        if plant_name == "reference" and case == 5:
            with pytest.raises(EulerSingularityError):
                fly(plant, CascadedPID(R50), initial_state(scenario.offsets, R50), 30.0)
            continue
        time = time_to_hover(fly(plant, CascadedPID(R50), initial_state(scenario.offsets, R50), 30.0))
        assert time is not None and time <= 18.0, (case, time)
        recovered += 1
    assert recovered == (9 if plant_name == "reference" else 10)
