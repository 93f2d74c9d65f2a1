"""Fault injection: every wrong number is refused with a message that names it, plants survive
threads and a user's own MuJoCo callback, and nothing diverges or hangs silently.

The recording and viewer faults (unreachable viewer, unwritable or filling paths, a killed
write) are in tests/test_recording_faults.py.
"""

from __future__ import annotations

import math
import subprocess
import sys
import threading

import mujoco
import numpy as np
import pytest

import mjheli
from mjheli import R50, MujocoPlant, ReferenceModel, trim
from mjheli.control.controller import HoverController
from mjheli.errors import (
    DivergenceError,
    EulerSingularityError,
    InputError,
    MjheliError,
    NonFiniteError,
    ParameterError,
    ReplayDivergedError,
    TrimError,
)
from mjheli.flights.flight import SCENARIOS, fly, initial_state, replay
from mjheli.physics.state import INPUT_NAMES, N_STATES, THETA, VELOCITY, P, Q
from mjheli.plants.mujoco import SCENE
from mjheli.plants.reference import MAX_EULER_TURN_PER_STEP

HOVER = trim()
PLANTS = (MujocoPlant, ReferenceModel)


# --- the reference model near the Euler singularity ----------------------------------------


def test_reference_model_stops_before_it_parts_from_the_quaternion_plant():
    """The issue's reproduction: trim with q = 20 rad/s for 600 steps passed within
    |cos theta| = 4.5e-3 of the singularity and then differed from MuJoCo by 7.6e-3 m/s. It now
    raises at theta = 0.83 rad, naming the time and theta, while the plants still agree to 1e-8
    (at 20 rad/s the two integrators differ by 1e-9 anyway, singularity or not)."""
    start = HOVER.state.copy()
    start[Q] = 20.0
    reference, mujoco_plant = ReferenceModel(), MujocoPlant()
    reference.reset(start), mujoco_plant.reset(start)
    with pytest.raises(EulerSingularityError, match=r"theta = 0\.83\d+ rad at t = 0\.04\d+ s") as info:
        for _ in range(600):
            agreed = np.abs(reference.step(HOVER.inputs)[VELOCITY] - mujoco_plant.step(HOVER.inputs)[VELOCITY]).max()
            assert agreed < 1e-8  # up to the step it refuses, the two plants agree
    assert "MuJoCo plant" in str(info.value)


@pytest.mark.parametrize("rate_ratio", [0.2, 0.5])
def test_just_inside_the_limit_the_reference_agrees_with_mujoco_to_1e_11(rate_ratio):
    """The measurement behind MAX_EULER_TURN_PER_STEP: a torque-free body pitching at 0.5 rad/s
    through theta = pi/2 with a roll rate of 0.2 or 0.5 times that passes the singularity at up
    to 8e-3 rad of Euler-angle turn a step, and both plants agree to 1e-11 in velocity and
    rates all the way through."""
    start = np.zeros(N_STATES)
    start[Q], start[P] = 0.5, 0.5 * rate_ratio
    reference, mujoco_plant = ReferenceModel(rotor=False), MujocoPlant(rotor=False)
    reference.reset(start), mujoco_plant.reset(start)
    closest, worst = 1.0, 0.0
    for _ in range(3600):  # past theta = pi/2 at 3.14 s
        a, b = reference.step([0.0] * 4), mujoco_plant.step([0.0] * 4)
        closest = min(closest, abs(math.cos(a[THETA])))
        worst = max(worst, np.abs(a[3:6] - b[3:6]).max(), np.abs(a[9:12] - b[9:12]).max())
    assert closest < 0.15  # it did pass close to the singularity
    assert worst < 1e-11
    assert 1e-3 * np.hypot(0.5, 0.5 * rate_ratio) * (1.0 / closest - 1.0) < MAX_EULER_TURN_PER_STEP


# --- impossible parameters and trims --------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(m=1000.0), r"trim needs u_col = 1\.405\d* , outside its actuator range \[0, 0\.175\]".replace(" ,", ",")),
        (dict(rho=1e-6), r"trim needs u_col = 6671\d\.\d, outside its actuator range \[0, 0\.175\]"),
    ],
)
def test_a_trim_beyond_the_actuators_is_refused(change, message):
    with pytest.raises(TrimError, match=message):
        trim(R50.replace(**change))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(g=0.0), "field 'g' must be positive, got 0.0"),
        (dict(g=np.float64(-9.81)), "field 'g' must be positive, got -9.81$"),
        (dict(a=-6.0), "field 'a' must be positive"),
        (dict(B=2.5), "field 'B' is a number of blades, a whole number, got 2.5"),
        (dict(A_Q=-1e-4), "field 'A_Q' must not be negative"),
        (dict(m=np.float64("nan")), "field 'm' must be finite, got nan$"),
        (dict(u_col_min=0.2), "field 'u_col_min' = 0.2 must be below 'u_col_max' = 0.175"),
    ],
)
def test_impossible_parameters_are_refused_with_plain_numbers(change, message):
    with pytest.raises(ParameterError, match=message) as info:
        R50.replace(**change)
    assert "np.float64" not in str(info.value)


# --- plants: step counts and inputs ---------------------------------------------------------


@pytest.mark.parametrize("kind", PLANTS)
@pytest.mark.parametrize("n", [0, -1, 1.5, "2", True, None, math.nan])
def test_bad_step_counts_are_errors_not_no_ops(kind, n):
    plant = kind()
    plant.reset(HOVER.state)
    with pytest.raises(InputError, match="the number of steps n must be a whole number >= 1"):
        plant.step(HOVER.inputs, n=n)
    assert plant.time == 0.0


@pytest.mark.parametrize("kind", PLANTS)
def test_whole_step_counts_of_any_number_type_are_taken(kind):
    plant = kind()
    plant.reset(HOVER.state)
    plant.step(HOVER.inputs, n=np.int64(2))
    plant.step(HOVER.inputs, n=3.0)
    assert plant.time == pytest.approx(0.005)


@pytest.mark.parametrize("kind", PLANTS)
@pytest.mark.parametrize(("index", "value"), [(0, 0.2), (1, -0.18), (2, -0.01), (2, 0.18), (3, 60.0)])
def test_inputs_beyond_the_actuator_limits_are_refused(kind, index, value):
    plant = kind()
    plant.reset(HOVER.state)
    inputs = HOVER.inputs.copy()
    inputs[index] = value
    lower, upper = R50.input_limits[index]
    with pytest.raises(InputError, match=rf"{INPUT_NAMES[index]} = {value:g} outside \[{lower:g}, {upper:g}\]"):
        plant.step(inputs)
    assert plant.time == 0.0
    controller = HoverController("derived")
    plant.step(controller.saturate(inputs))  # the controller's clipping is the way to get there


@pytest.mark.parametrize("kind", PLANTS)
def test_inputs_that_are_not_four_numbers_are_refused(kind):
    plant = kind()
    with pytest.raises(InputError, match="inputs must be 4 numbers"):
        plant.step(["a", "b", "c", "d"])
    with pytest.raises(InputError, match="inputs must have 4 entries"):
        plant.step([0.0, 0.0, 0.1])


@pytest.mark.parametrize("measurement", [[0.0] * 6, [0.0] * 8, [0.0, 0.0, 0.0, 0.0, 0.0, math.nan, 0.0]])
def test_controller_refuses_wrong_measurements(measurement):
    controller = HoverController("derived")
    with pytest.raises(InputError, match="measurement"):
        controller.command(measurement)


# --- divergence: one sentence first, MuJoCo's own warnings inside the error -----------------


@pytest.mark.parametrize("kind", PLANTS)
def test_a_divergence_leads_with_one_sentence_naming_the_worst_state(kind):
    plant = kind(R50.replace(u_col_max=1e5))
    plant.reset(HOVER.state)
    with pytest.raises(DivergenceError) as info:
        plant.step([0.0, 0.0, 1e4, 0.0], 200)
    first, *rest = str(info.value).splitlines()
    assert first.startswith(f"the {kind.name} plant diverged at t = ")
    assert "usually means" in first and len(first) < 400
    assert info.value.time >= 0.0 and set(info.value.state) >= {"u", "w", "q"}
    assert isinstance(info.value, NonFiniteError) and isinstance(info.value, MjheliError)
    if kind is MujocoPlant:
        assert rest and "qpos" in rest[0]


@pytest.mark.slow  # a separate process
def test_mujoco_warnings_print_nothing_and_write_no_log(tmp_path):
    """A diverging MuJoCo step in a fresh process, in an empty working directory: MuJoCo's
    'WARNING: Nan, Inf or huge value' reaches the error, not the console, and no
    MUJOCO_LOG.TXT appears."""
    code = (
        "import mjheli\n"
        "plant = mjheli.MujocoPlant(mjheli.R50.replace(u_col_max=1e5))\n"
        "plant.reset(mjheli.trim().state)\n"
        "try:\n    plant.step([0, 0, 1e4, 0], 200)\n"
        "except mjheli.errors.DivergenceError as error:\n    print('caught', 'MuJoCo said' in str(error))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "caught True"
    assert "WARNING" not in run.stdout + run.stderr
    assert list(tmp_path.iterdir()) == []


# --- threads and the process-global control callback ----------------------------------------


def _hover_flight(seconds: float = 0.5) -> np.ndarray:
    plant = MujocoPlant()
    plant.reset(initial_state(SCENARIOS[10].offsets))
    return np.array([plant.step(HOVER.inputs, n=10) for _ in range(round(seconds / 0.01))])


def test_plants_stepped_from_several_threads_fly_as_they_do_alone():
    alone = _hover_flight()
    results, errors = [None] * 3, []

    def worker(index: int) -> None:
        try:
            results[index] = _hover_flight()
        except Exception as error:  # reported below, with the thread's error
            errors.append(repr(error))

    threads = [threading.Thread(target=worker, args=(i,)) for i in range(3)]
    for thread in threads:
        thread.start()
    for _ in range(5):
        MujocoPlant()  # plants built while the others step, and a model of MuJoCo's own
        mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>")
    for thread in threads:
        thread.join(timeout=120)
    assert not errors
    for result in results:
        np.testing.assert_array_equal(result, alone)


def test_a_users_own_callback_is_kept_and_chained():
    """A user's mjcb_control is still installed after mjheli built and stepped a plant, and it
    keeps running for the user's own model while an mjheli plant is flown."""
    calls = []
    # the user's model is compiled first: MuJoCo's compiler cannot run with a Python callback installed
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.1'/></body></worldbody></mujoco>")
    data = mujoco.MjData(model)
    mujoco.set_mjcb_control(lambda m, d: calls.append(d.time))
    try:
        plant = MujocoPlant()
        plant.reset(HOVER.state)
        plant.step(HOVER.inputs, n=5)
        assert not calls  # the plant's own data went to the plant
        mujoco.mj_step(model, data)
        assert calls  # the user's callback ran for the user's model
        assert mujoco.get_mjcb_control() is not None
        np.testing.assert_allclose(plant.state[VELOCITY], MujocoPlant_after(5)[VELOCITY], rtol=0, atol=1e-15)
    finally:
        mujoco.set_mjcb_control(None)


def MujocoPlant_after(steps: int) -> np.ndarray:
    plant = MujocoPlant()
    plant.reset(HOVER.state)
    return plant.step(HOVER.inputs, n=steps)


def test_scene_compiles_while_no_plant_steps():
    assert mujoco.MjModel.from_xml_path(str(SCENE)).nbody == 2


# --- the replay keeps what it flew -----------------------------------------------------------


def test_a_drifting_replay_keeps_its_states_up_to_where_it_stopped():
    flight = fly(ReferenceModel(), HoverController("derived"), initial_state(SCENARIOS[10].offsets), duration=2.0)
    nudged = flight.__class__(**{**flight.__dict__, "applied": flight.applied + np.array([0.01, 0.0, 0.0, 0.0])})
    with pytest.raises(ReplayDivergedError) as info:
        replay(ReferenceModel(), nudged, max_deviation=1e-3)
    kept, stopped = info.value.states, info.value.time
    assert 1 <= len(kept) < len(flight.time) and stopped == pytest.approx(flight.time[len(kept)])
    np.testing.assert_array_equal(kept, replay(ReferenceModel(), nudged, max_deviation=1e9)[: len(kept)])


def test_version_is_the_installed_distributions():
    from importlib.metadata import version

    assert mjheli.__version__ == version("mjheli")
