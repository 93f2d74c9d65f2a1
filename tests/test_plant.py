"""The MuJoCo plant: its frames, MuJoCo's free-joint conventions, NASA's tumbling brick, the
agreement with the reference model, divergence and the process-global control callback."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import mjheli.plants.mujoco
import mjheli.plants.native
from mjheli import R50, ReferenceModel, trim
from mjheli.errors import DivergenceError, EulerSingularityError, NonFiniteError
from mjheli.physics.frames import body_to_earth, flip_yz, rotate
from mjheli.physics.helicopter import rotor_step
from mjheli.physics.state import CONTROL_ROTOR, EULER, N_STATES, RATES, ROTOR_STATES, THETA, VELOCITY
from mjheli.plants.mujoco import BODY, ROTOR_STATE_RATES, MujocoPlant

from nasa import read_rates as read_nasa_rates

BRICK = R50.replace(m=2.267961895, I_xx=0.002568217, I_yy=0.008421012, I_zz=0.009754656)
HOVER = trim()


def near_hover(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Trim plus small offsets: velocities ~0.5 m/s, angles ~0.05 rad, rates ~0.1 rad/s, flybar, inputs."""
    state = HOVER.state.copy()
    state[VELOCITY] += rng.normal(0.0, 0.5, 3)
    state[EULER] += rng.normal(0.0, 0.05, 3)
    state[RATES] += rng.normal(0.0, 0.1, 3)
    state[CONTROL_ROTOR] += rng.normal(0.0, [0.01, 0.01, 0.1, 0.1])
    inputs = HOVER.inputs + rng.normal(0.0, [0.01, 0.01, 0.005, 1.0])
    return state, inputs


def world_from_body(state: np.ndarray, x: float, y: float, z: float) -> tuple[float, float, float]:
    """An FRD body vector in MuJoCo's world frame, through the Euler angles (not MuJoCo's xmat)."""
    return flip_yz(*rotate(body_to_earth(*state[EULER]), x, y, z))


def bare_body(gravity: bool = False) -> MujocoPlant:
    plant = MujocoPlant(rotor=False)
    if not gravity:
        plant.model.opt.gravity[:] = 0.0
    return plant


# --- frames and MuJoCo's conventions -------------------------------------------------------


def test_state_round_trips_through_mujoco():
    rng = np.random.default_rng(0)
    plant = MujocoPlant()
    for _ in range(20):
        state, _ = near_hover(rng)
        state[EULER] += rng.uniform(-1.0, 1.0, 3)
        plant.reset(state)
        np.testing.assert_allclose(plant.state, state, rtol=0, atol=1e-12)


def test_free_joint_linear_velocity_is_world_frame_and_angular_is_body_frame():
    plant = bare_body()
    m, d = plant.model, plant.data
    quat = np.array([math.cos(0.4), math.sin(0.4), 0.0, 0.0])  # turned 0.8 rad about world x
    d.qpos[3:7] = quat
    d.qvel[:] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.qpos[0:3], [m.opt.timestep, 0.0, 0.0], atol=1e-15)  # along world x
    mujoco.mj_resetData(m, d)
    d.qpos[3:7] = quat
    d.qvel[:] = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]  # about the body's own z
    mujoco.mj_forward(m, d)
    z_before = d.xmat[1].reshape(3, 3)[:, 2].copy()
    mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.xmat[1].reshape(3, 3)[:, 2], z_before, atol=1e-15)  # body z is the axis


def test_xfrc_applied_is_a_world_wrench_at_the_com():
    plant = bare_body()
    m, d = plant.model, plant.data
    d.qpos[3:7] = [math.cos(0.3), 0.0, math.sin(0.3), 0.0]
    d.xfrc_applied[1] = [1.0, 2.0, 3.0, 0.0, 0.0, 0.0]
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(d.qacc[0:3], np.array([1.0, 2.0, 3.0]) / R50.m, rtol=1e-14)
    np.testing.assert_allclose(d.qacc[3:6], 0.0, atol=1e-15)


@pytest.mark.parametrize("axis", range(3))
def test_pure_torque_about_a_body_axis_spins_about_that_axis(axis):
    plant = bare_body()
    state = np.zeros(N_STATES)
    state[EULER] = [0.3, -0.4, 1.1]
    plant.reset(state)
    torque = [0.0, 0.0, 0.0]
    torque[axis] = 1.0  # N m about an FRD body axis
    plant.data.xfrc_applied[1, 3:6] = world_from_body(state, *torque)
    rates = plant.step([0.0, 0.0, 0.0, 0.0])[RATES]
    inertia = (R50.I_xx, R50.I_yy, R50.I_zz)[axis]
    expected = np.zeros(3)
    expected[axis] = plant.timestep / inertia
    np.testing.assert_allclose(rates, expected, rtol=1e-12, atol=1e-18)


@pytest.mark.agreement
def test_applied_wrench_is_the_reference_wrench_rotated_into_mujoco_world():
    rng = np.random.default_rng(1)
    plant = MujocoPlant()
    body = plant.model.body(BODY).id
    for _ in range(20):
        state, inputs = near_hover(rng)
        state[EULER] += rng.uniform(-1.0, 1.0, 3)
        plant.reset(state)
        plant.forward(inputs)
        step = rotor_step(R50, (*state[VELOCITY], *state[RATES]), state[ROTOR_STATES], inputs)
        expected = (*world_from_body(state, *step.rotor.force), *world_from_body(state, *step.rotor.torque))
        np.testing.assert_allclose(plant.data.xfrc_applied[body], expected, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.data.ctrl[ROTOR_STATE_RATES], step.rates, rtol=0, atol=1e-12)
        np.testing.assert_allclose(plant.data.act_dot, step.rates, rtol=0, atol=1e-12)


# --- NASA check-case 2, tumbling brick ------------------------------------------------------


@pytest.mark.agreement
def test_nasa_tumbling_brick_body_rates():
    table = read_nasa_rates()["Atmos_02_sim_01.csv"]
    times, reference = table[:, 0], table[:, 1:]
    plant = MujocoPlant(BRICK, rotor=False)
    state = np.zeros(N_STATES)
    state[RATES] = np.radians(reference[0])
    plant.reset(state)
    per_sample = round((times[1] - times[0]) / plant.timestep)
    rates = [np.degrees(plant.state[RATES])]
    for _ in times[1:]:
        rates.append(np.degrees(plant.step([0.0, 0.0, 0.0, 0.0], per_sample)[RATES]))
    assert plant.time == pytest.approx(times[-1], abs=1e-9)
    deviation = np.abs(np.array(rates) - reference).max()
    assert deviation < 1e-3, f"largest body-rate deviation {deviation:.3g} deg/s"


# --- agreement with the reference model -----------------------------------------------------


@pytest.mark.slow
@pytest.mark.agreement
@pytest.mark.parametrize("native", [True, False], ids=["native_callback", "python_callback"])
def test_agrees_with_reference_from_random_states_near_hover(native):
    rng = np.random.default_rng(2)
    plant, reference = MujocoPlant(native=native), ReferenceModel()
    worst = dict(velocity=0.0, attitude=0.0, rates=0.0)
    for _ in range(20):
        state, inputs = near_hover(rng)
        plant.reset(state)
        reference.reset(state)
        for _ in range(10):  # 1 s, compared every 0.1 s
            difference = np.abs(plant.step(inputs, 100) - reference.step(inputs, 100))
            worst["velocity"] = max(worst["velocity"], difference[VELOCITY].max())
            worst["attitude"] = max(worst["attitude"], difference[EULER].max())
            worst["rates"] = max(worst["rates"], difference[RATES].max())
    assert max(worst.values()) < 1e-11, worst  # measured 1.1e-13 m/s, 4.7e-15 rad, 5.2e-15 rad/s


@pytest.mark.agreement
def test_agrees_with_reference_from_the_operating_point_for_five_seconds():
    state, inputs = np.zeros(N_STATES), [0.0, 0.0, 0.1026, 0.0]
    plant, reference = MujocoPlant(), ReferenceModel()
    plant.reset(state)
    reference.reset(state)
    difference = np.abs(plant.step(inputs, 5000) - reference.step(inputs, 5000))
    assert difference[VELOCITY].max() < 1e-11, difference
    assert difference[EULER].max() < 1e-11, difference
    assert difference[RATES].max() < 1e-11, difference
    assert difference[CONTROL_ROTOR].max() < 1e-11, difference


def test_flies_through_theta_pi_over_2_where_euler_angles_are_singular():
    state = HOVER.state.copy()
    state[THETA] = math.pi / 2
    with pytest.raises(EulerSingularityError):
        ReferenceModel().derivatives(state, HOVER.inputs)
    plant = MujocoPlant()
    plant.reset(state)
    after = plant.step(HOVER.inputs, 200)
    assert np.isfinite(after).all()
    assert after[THETA] == pytest.approx(math.pi / 2, abs=0.05)


# --- divergence and bad values -------------------------------------------------------------


def test_absurd_inputs_raise_a_clear_error_and_never_reset():
    plant = MujocoPlant(R50.replace(u_col_max=1e5))  # limits wide enough to fly the absurd input
    plant.reset(HOVER.state)
    with pytest.raises(DivergenceError, match=r"diverged at t = 0\.\d+ s.*MuJoCo warnings"):
        plant.step([0.0, 0.0, 1e4, 0.0], 100)
    assert plant.time > 0.0  # not restarted from the model's initial state
    assert isinstance(DivergenceError("x"), NonFiniteError)


def test_huge_velocity_is_flagged_not_reset():
    plant = bare_body()
    state = np.zeros(N_STATES)
    state[VELOCITY] = [0.0, 0.0, 1e11]
    plant.reset(state)
    with pytest.raises(DivergenceError, match="mjWARN_BADQVEL"):
        plant.step([0.0, 0.0, 0.0, 0.0], 10)
    assert plant.time > 0.0 and abs(plant.data.qvel[2]) > 1e10


@pytest.mark.parametrize("where", ["state", "inputs"])
def test_non_finite_state_or_inputs_are_rejected(where):
    plant = MujocoPlant()
    values = {"state": np.zeros(N_STATES), "inputs": np.zeros(4)}
    values[where][-1] = math.nan
    with pytest.raises(NonFiniteError, match="not finite"):
        plant.reset(values["state"])
        plant.step(values["inputs"])


# --- the process-global control callback ---------------------------------------------------


def test_exception_in_the_python_callback_surfaces_from_step_and_uninstalls(monkeypatch):
    def broken(*args):
        raise ArithmeticError("rotor failed")

    monkeypatch.setattr(mjheli.plants.mujoco, "_native_installed", lambda: False)  # the Python callback's path
    monkeypatch.setattr(mjheli.plants.mujoco, "mujoco_stage", broken)
    before = mujoco.get_mjcb_control()
    plant = MujocoPlant()
    with pytest.raises(ArithmeticError, match="rotor failed"):
        plant.step(HOVER.inputs)
    assert mujoco.get_mjcb_control() is before


def test_several_plants_in_one_process_and_a_foreign_callback():
    rng = np.random.default_rng(3)
    (state_a, inputs_a), (state_b, inputs_b) = near_hover(rng), near_hover(rng)
    alone = MujocoPlant()
    alone.reset(state_a)
    expected_a = alone.step(inputs_a, 50)
    alone.reset(state_b)
    expected_b = alone.step(inputs_b, 50)

    foreign, a, b = MujocoPlant(rotor=False), MujocoPlant(), MujocoPlant()
    calls = []

    def callback(m, d):
        calls.append(d is foreign.data)

    mujoco.set_mjcb_control(callback)  # after the plants are built: compiling runs the callback too
    try:
        a.reset(state_a)
        b.reset(state_b)
        for _ in range(50):
            a.step(inputs_a)
            b.step(inputs_b)
        foreign.step([0.0, 0.0, 0.0, 0.0])
        assert mujoco.get_mjcb_control() is callback  # restored after each step
    finally:
        mujoco.set_mjcb_control(None)
    np.testing.assert_array_equal(a.state, expected_a)
    np.testing.assert_array_equal(b.state, expected_b)
    assert calls and all(calls)  # the foreign callback saw only its own data


def test_a_failed_start_up_check_falls_back_to_the_python_callback_with_one_warning(monkeypatch):
    """If the native callback's start-up check fails (here: the offsets check), plants say so
    once and fly on the Python callback, with the same results."""
    from mjheli.plants import native

    monkeypatch.setattr(native, "_state", {})  # a fresh process: nothing compiled, nothing checked
    monkeypatch.setattr(mjheli.plants.mujoco, "_checked", [])

    def wrong_layout(model, data):
        raise AssertionError("mjData.qvel is not at byte 0")

    monkeypatch.setattr(native, "verify", wrong_layout)
    state, inputs = near_hover(np.random.default_rng(4))
    expected = MujocoPlant(native=False)
    expected.reset(state)
    expected = expected.step(inputs, 50)
    plant = MujocoPlant()
    plant.reset(state)
    with pytest.warns(RuntimeWarning, match=r"native MuJoCo callback is off \(mjData.qvel is not at byte 0\)"):
        plant.step(inputs, 25)
    np.testing.assert_array_equal(plant.step(inputs, 25), expected)  # no second warning, same flight
    assert native.failure() == "mjData.qvel is not at byte 0"


def test_a_python_callback_plant_and_native_plants_in_other_threads_step_together():
    """While a plant on the Python callback holds the global slot, native plants stepping in
    other threads are served through it (it chains to the native callback with raw pointers)."""
    import threading

    state, inputs = near_hover(np.random.default_rng(5))
    alone = MujocoPlant()
    alone.reset(state)
    expected = alone.step(inputs, 400)
    results, errors = [], []

    def native_worker():
        try:
            plant = MujocoPlant()
            plant.reset(state)
            results.append(plant.step(inputs, 400))
        except Exception as error:  # reported below
            errors.append(repr(error))

    python_plant = MujocoPlant(native=False)
    python_plant.reset(state)
    worker = threading.Thread(target=native_worker)
    worker.start()
    for _ in range(40):
        python_plant.step(inputs, 10)
    worker.join(timeout=60)
    assert not errors
    np.testing.assert_array_equal(results[0], expected)
    np.testing.assert_array_equal(python_plant.state, expected)


def test_building_plants_in_one_thread_never_skips_a_users_callback_in_another():
    """A user's own model steps with its own Python control callback in one thread while plants
    are built in another: every one of the user's steps runs the callback (building a plant
    compiles a model, and compiling never swaps the global callback)."""
    import threading

    user_model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><freejoint/><geom size=".1"/></body></worldbody></mujoco>')
    user_data = mujoco.MjData(user_model)
    calls, errors, steps, built = [0], [], [0], threading.Event()

    def users_callback(m, d):
        calls[0] += d is user_data

    def users_loop():
        try:
            while not built.is_set() or steps[0] < 1000:
                mujoco.mj_step(user_model, user_data)
                steps[0] += 1
        except Exception as error:  # reported below
            errors.append(repr(error))

    mujoco.set_mjcb_control(users_callback)
    try:
        worker = threading.Thread(target=users_loop)
        worker.start()
        try:
            plants = [MujocoPlant() for _ in range(10)]
        finally:
            built.set()
            worker.join(timeout=60)
        assert mujoco.get_mjcb_control() is users_callback
    finally:
        mujoco.set_mjcb_control(None)
    assert not errors
    assert steps[0] >= 1000 and calls[0] == steps[0]
    hover = trim()
    for plant in plants[:2]:
        plant.reset(hover.state)
    np.testing.assert_array_equal(plants[0].step(hover.inputs, 20), plants[1].step(hover.inputs, 20))  # built alike


@pytest.mark.skipif(mjheli.plants.native.callback() is None, reason="runs the native callback, which NUMBA_DISABLE_JIT turns off")
def test_the_native_callback_acts_only_on_tags_this_process_wrote():
    """A model whose userdata imitates a plant's tag (the magic number, an address, a length) but
    not its keyed check is left alone: no rotor force, no read of the memory it points at."""
    from mjheli.plants import native

    plant = MujocoPlant()
    hover = trim()
    plant.reset(hover.state)
    plant.forward(hover.inputs)
    applied = plant.data.xfrc_applied[plant.model.body(BODY).id].copy()
    assert np.any(applied) and mujoco.get_mjcb_control() is native.callback().ctypes

    genuine = np.array(native.tag(plant._block))
    wrong_check = genuine + np.array([0.0, 0.0, 0.0, 1.0])
    for forged in (wrong_check, [native.MAGIC, 8.0, 1.0e6, 0.0], [native.MAGIC, -1.0, 10.0, 0.0]):
        plant.data.xfrc_applied[:] = 0.0
        plant.data.userdata[:] = forged
        mujoco.mj_forward(plant.model, plant.data)
        assert not np.any(plant.data.xfrc_applied), forged
    plant.data.userdata[:] = genuine
    mujoco.mj_forward(plant.model, plant.data)
    np.testing.assert_array_equal(plant.data.xfrc_applied[plant.model.body(BODY).id], applied)
