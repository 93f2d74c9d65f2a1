"""The Gymnasium environments (mjheli.envs): registration, spaces, reward, termination, seeding, and
the vector environment against single ones."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mjheli.envs
from mjheli.campaigns.envelope import Envelope
from mjheli.conditions.flight_conditions import Conditions, Turbulence, Wind
from mjheli.conditions.sensors import SensorSpec
from mjheli.control.trim import trim
from mjheli.envs import task
from mjheli.envs.hover import HoverEnv
from mjheli.errors import InputError
from mjheli.physics.frames import body_to_earth
from mjheli.physics.params import R50
from mjheli.physics.state import STATE_NAMES

CALM = Envelope(start={"u": (-2.0, 2.0), "v": (-2.0, 2.0), "phi": (-0.2, 0.2), "q": (-0.3, 0.3)})


def test_importing_the_package_registers_the_ids_and_mjheli_alone_leaves_gymnasium_out():
    for id in ("mjheli/Hover-v0", "mjheli/Waypoints-v0"):
        spec = gymnasium.spec(id)
        assert spec.max_episode_steps == mjheli.envs.MAX_EPISODE_STEPS == 1500
        assert gymnasium.make(id).unwrapped.steps_per_action == 20  # 20 ms of 1 ms steps
    code = "import sys, mjheli; assert 'gymnasium' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("id", ["mjheli/Hover-v0", "mjheli/Waypoints-v0"])
def test_gymnasiums_checker_passes_on_the_reference_model(id):
    check_env(gymnasium.make(id).unwrapped)


def test_gymnasiums_checker_passes_on_mujoco():
    check_env(gymnasium.make("mjheli/Hover-v0", plant="mujoco", envelope=CALM).unwrapped)


def test_the_spaces_and_the_observation_of_a_known_state():
    env = HoverEnv()
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert env.observation_space.shape == (len(HoverEnv.OBSERVATION_NAMES),) == (15,)
    assert np.isfinite(env.observation_space.low).all() and np.isfinite(env.observation_space.high).all()
    observation, _ = env.reset(seed=0, options={"start": {"x": 3.0, "u": 2.0, "phi": 0.5, "psi": -3.0, "q": 0.25}})
    state = env.plant.state
    expected = dict(zip(STATE_NAMES, state))
    expected |= {"dx": state[0], "dy": state[1], "dz": state[2]}
    for angle in ("phi", "theta", "psi"):
        expected[f"sin_{angle}"], expected[f"cos_{angle}"] = math.sin(expected[angle]), math.cos(expected[angle])
    assert observation.tolist() == [np.float32(expected[name]) for name in HoverEnv.OBSERVATION_NAMES]
    # beyond the bounds an entry is clipped to them, in float32
    clipped = task.observe(np.r_[state[:2], -80.0, state[3:5], -150.0, state[6:]][np.newaxis], np.zeros((1, 3)))[0]
    assert clipped.dtype == np.float32 and clipped[2] == -50.0 and clipped[5] == -100.0


def test_actions_map_affinely_onto_the_input_limits():
    limits = R50.input_limits
    assert np.array_equal(task.to_inputs(-np.ones(4), limits), limits[:, 0])
    assert np.array_equal(task.to_inputs(np.ones(4), limits), limits[:, 1])
    assert np.allclose(task.to_inputs(np.zeros(4), limits), limits.mean(axis=1), rtol=0, atol=1e-15)
    trimmed = trim(R50).inputs
    assert np.allclose(task.to_inputs(task.to_actions(trimmed, limits), limits), trimmed, rtol=0, atol=1e-15)


def test_the_reward_is_the_documented_formula():
    env = HoverEnv(position_weight=0.02)
    state = trim(R50).state
    state[:12] = [3.0, -4.0, 0.0, 0.3, -0.2, 0.1, 0.05, -0.02, 6.3, 0.1, 0.2, -0.3]  # in hover: psi = 6.3 wraps to 0.0168
    action = np.array([0.5, -0.5, 0.2, 0.0])
    psi = 6.3 - 2.0 * math.pi
    cost = (0.02 * 5.0 + 0.01 * (0.09 + 0.04 + 0.01) + 0.5 * (0.05**2 + 0.02**2 + psi**2) + 0.1 * (0.01 + 0.04 + 0.09)
               + 0.01 * float(((action - env.trim_action) ** 2).sum()))
    reward = task.rewards(state[np.newaxis], np.zeros((1, 3)), action[np.newaxis], env.trim_action, 0.02, [False])[0]
    assert reward == pytest.approx(1.0 + math.exp(-cost), rel=0, abs=1e-12)
    state[3] = 0.5  # u = 0.5 m/s is outside the hover box: no bonus
    outside = task.rewards(state[np.newaxis], np.zeros((1, 3)), action[np.newaxis], env.trim_action, 0.02, [True])[0]
    assert outside == pytest.approx(math.exp(-cost - 0.01 * (0.25 - 0.09)) - 100.0, rel=0, abs=1e-12)


@pytest.mark.parametrize(("start", "conditions", "why"), [
    ({"x": 49.99, "u": 10.0}, None, "more than 50 m from the target"),
    ({"phi": 2.0}, None, "tilted beyond pi/2"),
    ({"w": 20.0}, Conditions(height=0.2), "reached the ground, 0.2 m below"),
    ({"theta": 1.5, "q": 3.0}, None, "the reference plant failed: the reference model reached theta"),
])
def test_an_episode_terminates_with_the_reason_and_never_raises(start, conditions, why):
    env = HoverEnv(conditions=conditions)
    env.reset(seed=0, options={"start": start})
    for _ in range(50):
        observation, reward, terminated, truncated, info = env.step(env.trim_action.astype(np.float32))
        if terminated:
            break
    assert terminated and not truncated and info["termination"].startswith(why), info
    assert env.observation_space.contains(observation) and reward < -100.0 + 2.0


def test_registration_truncates_after_max_episode_steps():
    env = gymnasium.make("mjheli/Hover-v0", max_episode_steps=3, envelope=CALM)
    env.reset(seed=2)
    flags = [env.step(env.unwrapped.trim_action.astype(np.float32))[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]


def episode(env, seed: int, steps: int, action_seed: int) -> list:
    actions = np.random.default_rng(action_seed).uniform(-0.3, 0.3, (steps, 4))
    observation, _ = env.reset(seed=seed)
    out = [observation]
    for action in actions:
        out.extend(env.step(np.clip(env.unwrapped.trim_action + action, -1.0, 1.0).astype(np.float32))[:4])
    return out


def test_the_same_seed_gives_a_bit_identical_episode():
    env = gymnasium.make("mjheli/Hover-v0", envelope=CALM)
    first, again = episode(env, 7, 40, 1), episode(env, 7, 40, 1)
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    other = episode(env, 8, 40, 1)
    assert not np.array_equal(first[0], other[0])


def test_waypoints_draw_a_target_within_the_box_that_the_observation_is_relative_to():
    env = gymnasium.make("mjheli/Waypoints-v0")
    targets = []
    for seed in range(20):
        observation, _ = env.reset(seed=seed)
        target = env.unwrapped.target
        targets.append(target)
        assert np.array_equal(observation[:3], (env.unwrapped.plant.state[:3] - target).astype(np.float32))
    assert np.all(np.abs(targets) <= task.WAYPOINT_BOX) and np.ptp(np.array(targets), axis=0).min() > 1.0
    observation, _ = env.reset(seed=0, options={"target": [10.0, -5.0, -2.0], "start": {}})
    assert observation[:3].tolist() == [-10.0, 5.0, 2.0]


def test_a_helicopter_carried_by_a_steady_wind_flies_the_still_air_hover_shifted_by_it():
    """Galilean invariance: every force is the air's, so hover trim moving with a 5 m/s north wind
    keeps the attitude of still-air hover at trim inputs, and its position runs ahead by 5 m/s x t."""
    wind = np.array([5.0, 0.0, 0.0])
    trimmed = trim(R50).state
    to_body = np.array(body_to_earth(*trimmed[6:9])).reshape(3, 3).T
    carried = dict(zip(("u", "v", "w"), to_body @ wind))
    still, windy = HoverEnv(), HoverEnv(conditions=Conditions(wind=Wind(north=5.0), height=100.0))
    still.reset(seed=0, options={"start": {}})
    windy.reset(seed=0, options={"start": carried})
    for _ in range(25):  # 0.5 s
        for env in (still, windy):
            env.step(env.trim_action.astype(np.float32))
    assert windy.plant.wind.tolist() == [5.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    a, b = still.plant.state, windy.plant.state
    assert np.abs(b[:3] - a[:3] - wind * 0.5).max() < 1e-9
    assert np.abs(b[6:] - a[6:]).max() < 1e-9
    assert np.abs(b[3:6] - a[3:6] - np.array(body_to_earth(*b[6:9])).reshape(3, 3).T @ wind).max() < 1e-9
    assert abs(a[0]) < 1e-3  # still air: trim holds


@pytest.mark.parametrize(("make", "words"), [
    (lambda: HoverEnv(plant="jet"), "plant must be one of"),
    (lambda: HoverEnv(conditions=Conditions(wind=Wind(north=5.0), turbulence=Turbulence())), "steady wind with instant actuators"),
    (lambda: HoverEnv(sensors=SensorSpec(gyro_noise=0.01)), "observe the true state"),
    (lambda: HoverEnv(envelope=Envelope(parameters={"m": (-0.1, 0.1)})), "draw only starts"),
    (lambda: HoverEnv(target_box=(1.0, -1.0, 0.0)), "target_box half-widths"),
    (lambda: HoverEnv(position_weight=-0.1), "must not be negative"),
    (lambda: HoverEnv(conditions=Conditions(height=4.0), target_box=task.WAYPOINT_BOX), "reach z = 5 m, the ground"),
    (lambda: gymnasium.make_vec("mjheli/Hover-v0", 2, vectorization_mode="vector_entry_point", plant="mujoco"), "reference model only"),
])
def test_bad_construction_is_one_clear_error(make, words):
    with pytest.raises(InputError, match=words):
        make()


@pytest.mark.parametrize(("call", "words"), [
    (lambda env: env.step([2.0, 0.0, 0.0, 0.0]), r"must lie in \[-1, 1\]"),
    (lambda env: env.step([0.0, 0.0, 0.0]), "shape"),
    (lambda env: env.step([math.nan, 0.0, 0.0, 0.0]), r"must lie in \[-1, 1\]"),
    (lambda env: env.reset(options={"wind": 3}), "unknown reset option"),
    (lambda env: env.reset(options={"start": {"x": 20.0}, "target": [0.0, 0.0, 200.0]}), "above the ground"),
])
def test_bad_use_is_one_clear_error(call, words):
    env = HoverEnv()
    env.reset(seed=0)
    with pytest.raises(InputError, match=words):
        call(env)


@pytest.mark.parametrize("id", ["mjheli/Hover-v0", "mjheli/Waypoints-v0"])
def test_the_vector_env_agrees_with_single_envs_step_for_step_through_autoresets(id):
    """Same seeds (s + i), same actions; the episodes end by failure, by leaving the bounds and by
    truncation at 30 steps, and reset on the next step (next-step autoreset)."""
    n, steps, limit = 6, 70, 30
    rough = Envelope(start={"u": (-14.0, 14.0), "w": (-10.0, 30.0), "phi": (-1.2, 1.2), "theta": (-1.4, 1.4), "q": (-1.0, 1.0)})
    vector = gymnasium.make_vec(id, n, vectorization_mode="vector_entry_point", max_episode_steps=limit, envelope=rough)
    assert vector.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    singles = [gymnasium.make(id, max_episode_steps=limit, envelope=rough) for _ in range(n)]
    observations, _ = vector.reset(seed=11)
    expected = np.array([env.reset(seed=11 + i)[0] for i, env in enumerate(singles)])
    assert np.array_equal(observations, expected)
    actions = np.random.default_rng(3).uniform(-1.0, 1.0, (steps, n, 4)).astype(np.float32)
    ended = np.zeros(n, dtype=bool)
    seen = {"terminated": 0, "truncated": 0, "failure": 0}
    for k in range(steps):
        observations, rewards, terminated, truncated, info = vector.step(actions[k])
        for i, env in enumerate(singles):
            if ended[i]:
                single = (env.reset()[0], 0.0, False, False)
            else:
                *single, single_info = env.step(actions[k, i])
                if single[2]:
                    assert info["termination"][i] == single_info["termination"]
                    seen["failure"] += "plant failed" in single_info["termination"]
            assert np.abs(observations[i] - single[0]).max() <= 1e-12 and abs(rewards[i] - single[1]) <= 1e-12
            assert (terminated[i], truncated[i]) == (single[2], single[3]), (k, i)
        seen["terminated"] += terminated.sum()
        seen["truncated"] += truncated.sum()
        ended = terminated | truncated
    assert seen["terminated"] >= 2 and seen["truncated"] >= 2 and seen["failure"] >= 1, seen


@pytest.mark.rl
def test_the_sb3_adapter_resets_in_the_step_that_ends_an_episode_and_keeps_its_last_observation():
    from mjheli.envs.sb3 import sb3_vec_env

    n, limit = 3, 5
    vector = gymnasium.make_vec("mjheli/Hover-v0", n, vectorization_mode="vector_entry_point", max_episode_steps=limit, envelope=CALM)
    singles = [gymnasium.make("mjheli/Hover-v0", max_episode_steps=limit, envelope=CALM) for _ in range(n)]
    adapter = sb3_vec_env(vector)
    adapter.seed(5)
    observations = adapter.reset()
    assert np.array_equal(observations, [env.reset(seed=5 + i)[0] for i, env in enumerate(singles)])
    actions = np.random.default_rng(0).uniform(-0.2, 0.2, (2 * limit, n, 4)).astype(np.float32)
    for k in range(2 * limit):
        observations, rewards, dones, infos = adapter.step(actions[k])
        for i, env in enumerate(singles):
            single, reward, terminated, truncated, _ = env.step(actions[k, i])
            assert reward == rewards[i] and dones[i] == (terminated or truncated)
            if dones[i]:
                assert np.array_equal(infos[i]["terminal_observation"], single) and infos[i]["TimeLimit.truncated"]
                single = env.reset()[0]
            assert np.array_equal(observations[i], single)
    assert dones.all()  # truncated at 5 and 10 steps


@pytest.mark.rl
def test_train_ppo_runs_a_tiny_training_and_saves_the_policy(tmp_path):
    spec = importlib.util.spec_from_file_location("scripts_train_ppo", Path(__file__).resolve().parents[1] / "scripts" / "train_ppo.py")
    train_ppo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train_ppo)
    out = tmp_path / "policy.zip"
    result = train_ppo.run(timesteps=128, envs=4, n_steps=32, out=out, max_episode_steps=20)
    assert out.stat().st_size > 0 and len(result["returns"]) >= 4 and math.isfinite(result["mean_return"])
