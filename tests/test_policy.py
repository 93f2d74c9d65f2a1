"""A trained policy as a controller: the shipped PPO policy is a `Controller` that flies without
PyTorch, its network file is checked when read, and (with the rl extra) its numpy network acts as
SB3's own predict; a short training improves the policy's return."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from mjheli.control.controllers import make_controller
from mjheli.control.interface import Controller
from mjheli.envs import task
from mjheli.envs.policy import HOVER_PPO, PolicyController, load_policy
from mjheli.errors import ResultsError
from mjheli.flights.flight import SCENARIOS, fly, initial_state
from mjheli.physics.params import R50
from mjheli.physics.state import STATE_NAMES
from mjheli.plants.registry import make_plant

ROOT = Path(__file__).resolve().parents[1]


def _train_ppo():
    spec = importlib.util.spec_from_file_location("scripts_train_ppo", ROOT / "scripts" / "train_ppo.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_registered_ppo_is_the_shipped_policy_and_flies_within_the_limits():
    controller = make_controller("ppo", R50)
    assert isinstance(controller, Controller) and controller.name == "ppo" and controller.sample_time == 0.02
    flight = fly(make_plant("reference", R50), controller, initial_state(SCENARIOS[10].offsets, R50), 2.0)
    lower, upper = R50.input_limits[:, 0], R50.input_limits[:, 1]
    assert len(flight.time) == 101 and ((flight.applied >= lower) & (flight.applied <= upper)).all()
    record = json.loads(HOVER_PPO.with_suffix(".json").read_text())  # the README's training time comes from it
    assert record["env"] == "mjheli/Hover-v0" and record["timesteps"] > 0 and record["wall_time"] > 0


def test_the_policy_sees_the_observation_the_environments_give():
    """The controller's observation (12 states) becomes the environment's 15 values, target the origin."""
    state = initial_state(SCENARIOS[9].offsets, R50)
    seen = []

    class Recorder(PolicyController):
        def update(self, t, observation):
            seen.append(task.observe(np.asarray(observation)[np.newaxis], np.zeros((1, 3)))[0])
            return super().update(t, observation)

    Recorder(R50).update(0.0, state[: len(STATE_NAMES[:12])])
    assert np.array_equal(seen[0], task.observe(state[np.newaxis], np.zeros((1, 3)))[0])


def _policy(path, **changes):
    """A policy file of one layer, 15 observations to 4 actions, with `changes` (None: left out)."""
    arrays = {"mean": np.zeros(15), "var": np.ones(15), "epsilon": np.float64(1e-8), "clip": np.float64(10.0),
              "weight_0": np.zeros((4, 15), np.float32), "bias_0": np.zeros(4, np.float32)} | changes
    np.savez(path, **{name: value for name, value in arrays.items() if value is not None})


@pytest.mark.parametrize("damage, message", [
    (lambda path: path.write_bytes(b"not a policy"), "not a policy written by export_policy"),
    (lambda path: _policy(path, mean=None), "not a policy written by export_policy"),
    (lambda path: _policy(path, var=-np.ones(15)), "observation scaling is not 15 finite means and variances"),
    (lambda path: _policy(path, weight_0=np.zeros((4, 12), np.float32)), "do not chain from 15 observations"),
    (lambda path: _policy(path, weight_0=np.zeros((3, 15), np.float32), bias_0=np.zeros(3, np.float32)), "gives 3 actions, not 4"),
    (lambda path: _policy(path, weight_0=np.full((4, 15), np.nan, np.float32)), "non-finite"),
])
def test_a_damaged_policy_file_is_refused_in_one_line(tmp_path, damage, message):
    path = tmp_path / "policy.npz"
    damage(path)
    with pytest.raises(ResultsError, match=message) as raised:
        load_policy(path)
    assert "\n" not in str(raised.value) and str(path) in str(raised.value)
    _policy(path)
    assert load_policy(path)[1][0][0].shape == (4, 15)  # the undamaged file loads


@pytest.mark.rl
def test_the_exported_network_acts_as_sb3s_predict(tmp_path):
    from stable_baselines3 import PPO

    result = _train_ppo().run(timesteps=256, envs=4, n_steps=64, batch_size=64, out=tmp_path / "policy")
    model, normalize = PPO.load(tmp_path / "policy.zip", device="cpu"), result["normalize"]
    assert normalize.obs_rms.count > 256  # trained scaling, not the identity
    controller = PolicyController(R50, tmp_path / "policy.npz")
    rng = np.random.default_rng(3)
    hover = initial_state({}, R50)
    for _ in range(100):
        state = hover.copy()
        state[:12] += rng.normal(0.0, 1.0, 12)
        seen = task.observe(state[np.newaxis], np.zeros((1, 3)))[0]
        expected, _ = model.predict(normalize.normalize_obs(seen), deterministic=True)
        actions = task.to_actions(controller.update(0.0, state[:12]), R50.input_limits)
        assert np.abs(actions - expected).max() <= 1e-6  # float32 arithmetic in torch, float64 here
    assert result["timesteps"] >= 256


@pytest.mark.slow
@pytest.mark.rl
def test_a_short_training_improves_the_return():
    """The deterministic policy's mean return on the same 16 starts of Hover-v0, untrained and after
    600,000 steps (about a minute here; the README's learning curve shows where that is)."""
    import gymnasium

    train_ppo = _train_ppo()
    before = train_ppo.run(timesteps=0, seed=1)
    after = train_ppo.run(timesteps=600_000, seed=1)

    def mean_return(trained: dict) -> float:
        returns = []
        for seed in range(16):
            env = gymnasium.make("mjheli/Hover-v0")
            observation, _ = env.reset(seed=1000 + seed)
            total, done = 0.0, False
            while not done:
                action, _ = trained["model"].predict(trained["normalize"].normalize_obs(observation), deterministic=True)
                observation, reward, terminated, truncated, _ = env.step(action)
                total, done = total + reward, terminated or truncated
            returns.append(total)
        return float(np.mean(returns))

    untrained, trained = mean_return(before), mean_return(after)
    assert math.isfinite(untrained) and trained > untrained + 100.0, (untrained, trained)


@pytest.mark.slow
def test_the_shipped_policy_reaches_hover_in_every_case_of_table_11_5_on_mujoco():
    """Its README column: every case within the 30 s flight (the times are the README's to give)."""
    from mjheli.flights.flight import time_to_hover

    controller = make_controller("ppo", R50)
    for case, scenario in SCENARIOS.items():
        flight = fly(make_plant("mujoco", R50), controller, initial_state(scenario.offsets, R50), 30.0)
        assert time_to_hover(flight) is not None, case


@pytest.mark.parametrize("arguments, message", [
    (["--timesteps", "-5"], "argument --timesteps: must be at least 1"),
    (["--envs", "0"], "argument --envs: must be at least 1"),
    (["--out", "{dir}/absent/policy"], "argument --out: cannot write the policy to"),
    (["--out="], "argument --out: cannot write the policy to '': the path is empty"),
    (["--figure", "{dir}/absent/curve.png"], "argument --figure: cannot write the figure to"),
])
def test_train_ppo_refuses_bad_arguments_in_one_line_before_it_trains(tmp_path, capsys, arguments, message):
    with pytest.raises(SystemExit) as raised:
        _train_ppo().main([argument.format(dir=tmp_path) for argument in arguments])
    err = capsys.readouterr().err.strip().splitlines()
    assert raised.value.code == 2 and message in err[-1] and "Traceback" not in "\n".join(err)
    assert list(tmp_path.iterdir()) == []
