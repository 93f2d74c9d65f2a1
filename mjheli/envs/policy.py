"""A policy trained on the environments, flown as a `mjheli.control.interface.Controller`.

`export_policy` writes the deterministic action of a Stable-Baselines3 `MlpPolicy` (tanh layers,
then the action layer: the mean of its Gaussian) and the observation scaling it was trained with
(SB3's `VecNormalize`) as plain arrays; `PolicyController` evaluates them with numpy on the
observation the environments give (`mjheli.envs.task.observe`, target the
origin) and maps the action onto the inputs as the environments do, so a trained policy flies
through `fly`, `scenarios` and `campaign` with the default install, without PyTorch.

    mjheli fly --controller mjheli.envs.policy:hover_ppo       # the policy scripts/train_ppo.py trained
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjheli.control.design import SAMPLE_TIME
from mjheli.envs import task
from mjheli.errors import InputError, ResultsError
from mjheli.physics.params import MODEL_DIR, Params

HOVER_PPO = MODEL_DIR / "policies" / "hover-ppo.npz"


def export_policy(model, normalize, path: Path) -> None:
    """The weights of `model.policy`'s action path (an SB3 ActorCriticPolicy with a flat MLP) into
    `path` (.npz): weight_k, bias_k for each layer, tanh between them, none after the last; and
    `normalize`'s (a VecNormalize) observation scaling: clip((o - mean) / sqrt(var + epsilon), +-clip)."""
    import torch
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy = model.policy
    layers = [*policy.mlp_extractor.policy_net, policy.action_net]
    linear = [layer for layer in layers if isinstance(layer, torch.nn.Linear)]
    if any(not isinstance(layer, (torch.nn.Linear, torch.nn.Tanh)) for layer in layers) or \
            not isinstance(policy.pi_features_extractor, FlattenExtractor) or policy.squash_output:
        raise InputError("export_policy takes an MlpPolicy of Linear and Tanh layers without squashing")
    arrays = {"mean": normalize.obs_rms.mean.astype(np.float64), "var": normalize.obs_rms.var.astype(np.float64),
              "epsilon": np.float64(normalize.epsilon), "clip": np.float64(normalize.clip_obs)}
    for k, layer in enumerate(linear):
        arrays[f"weight_{k}"] = layer.weight.detach().numpy().astype(np.float32)
        arrays[f"bias_{k}"] = layer.bias.detach().numpy().astype(np.float32)
    np.savez(path, **arrays)


SCALING = ("mean", "var", "epsilon", "clip")


def load_policy(path: Path) -> tuple[dict[str, np.ndarray], list[tuple[np.ndarray, np.ndarray]]]:
    """The scaling and the layers `export_policy` wrote, checked: finite, shapes that chain from the
    observation to 4 actions."""
    try:
        with np.load(path) as arrays:
            scaling = {name: arrays[name] for name in SCALING}
            layers = [(arrays[f"weight_{k}"], arrays[f"bias_{k}"]) for k in range((len(arrays.files) - len(SCALING)) // 2)]
    except (OSError, KeyError, ValueError) as error:
        raise ResultsError(f"{path}: not a policy written by export_policy ({error}); train one with scripts/train_ppo.py") from None
    width = len(task.OBSERVATION_NAMES)
    if any(scaling[name].shape != (width,) for name in ("mean", "var")) or not all(np.isfinite(a).all() for a in scaling.values()) \
            or (scaling["var"] < 0.0).any() or scaling["epsilon"] <= 0.0 or scaling["clip"] <= 0.0:
        raise ResultsError(f"{path}: its observation scaling is not {width} finite means and variances with a positive "
                           "epsilon and clip; train one with scripts/train_ppo.py")
    for weight, bias in layers:
        if weight.ndim != 2 or weight.shape[1] != width or bias.shape != (weight.shape[0],) or not np.isfinite(weight).all() \
                or not np.isfinite(bias).all():
            raise ResultsError(f"{path}: its layers do not chain from {len(task.OBSERVATION_NAMES)} observations to 4 actions "
                               "or hold non-finite numbers; train one with scripts/train_ppo.py")
        width = weight.shape[0]
    if not layers or width != 4:
        raise ResultsError(f"{path}: its last layer gives {width} actions, not 4; train one with scripts/train_ppo.py")
    return scaling, layers


class PolicyController:
    """The policy of `path` (`export_policy`) holding hover at the origin, on the helicopter `params`."""

    sample_time = SAMPLE_TIME  # s, one environment step

    def __init__(self, params: Params, path: Path = HOVER_PPO, name: str = "ppo"):
        scaling, self.layers = load_policy(path)
        self._mean, self._clip = scaling["mean"], float(scaling["clip"])
        self._scale = np.sqrt(scaling["var"] + scaling["epsilon"])
        self.limits = params.input_limits
        self.name = name
        self._target = np.zeros((1, 3))

    def reset(self) -> None:
        """A policy of an MLP holds no state."""

    def update(self, t: float, observation: np.ndarray) -> np.ndarray:
        """The inputs for `observation` (`mjheli.OBSERVATION_NAMES`): the policy's mean action, clipped
        to [-1, 1] as SB3's predict clips it, onto the input ranges."""
        seen = task.observe(np.asarray(observation, dtype=float)[np.newaxis], self._target)[0]
        activation = np.clip((seen - self._mean) / self._scale, -self._clip, self._clip).astype(np.float32)
        for k, (weight, bias) in enumerate(self.layers):
            activation = weight @ activation + bias
            if k < len(self.layers) - 1:
                activation = np.tanh(activation)
        return task.to_inputs(np.clip(activation, -1.0, 1.0), self.limits)


def hover_ppo(params: Params) -> PolicyController:
    """The PPO policy trained on mjheli/Hover-v0 by scripts/train_ppo.py, shipped with the package."""
    return PolicyController(params)
