"""The vector environment as a Stable-Baselines3 `VecEnv` (the `rl` extra), for SB3's algorithms.

SB3 resets an episode in the step that ends it (same-step autoreset) and hands the episode's last
observation in that step's info as "terminal_observation", with "TimeLimit.truncated" for a
truncation; `sb3_vec_env` wraps a `HoverVectorEnv` (next-step autoreset) so that it does: the ended
episodes are reset at once through the vector environment's reset_mask, drawing what their next
step would have drawn. Stable-Baselines3 is imported on the first call, so this module imports
without it.
"""

from __future__ import annotations

import functools

import numpy as np

from mjheli.envs.vector import HoverVectorEnv
from mjheli.errors import InputError


@functools.cache
def _adapter() -> type:
    try:
        from stable_baselines3.common.vec_env import VecEnv
    except ModuleNotFoundError:
        raise ImportError("the SB3 adapter needs Stable-Baselines3 and PyTorch: pip install 'mjheli[rl]'") from None

    class Sb3HoverVecEnv(VecEnv):
        """`HoverVectorEnv` behind SB3's interface (see the module docstring)."""

        def __init__(self, venv: HoverVectorEnv):
            self.venv = venv
            super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
            self._actions = None

        def reset(self):
            options = self._options[0]
            if any(o != options for o in self._options):
                raise InputError("the vector environment resets every episode with the same options: set_options(one dict)")
            observations, _ = self.venv.reset(seed=list(self._seeds), options=options or None)
            self._reset_seeds()
            self._reset_options()
            return observations

        def step_async(self, actions: np.ndarray) -> None:
            self._actions = actions

        def step_wait(self):
            observations, rewards, terminated, truncated, info = self.venv.step(self._actions)
            dones = terminated | truncated
            infos = [{"TimeLimit.truncated": bool(truncated[i] and not terminated[i])} for i in range(self.num_envs)]
            if dones.any():
                for i in np.flatnonzero(dones):
                    infos[i]["terminal_observation"] = observations[i]
                    if terminated[i]:
                        infos[i]["termination"] = info["termination"][i]
                observations, _ = self.venv.reset(options={"reset_mask": dones})
            return observations, rewards, dones, infos

        def close(self) -> None:
            self.venv.close()

        def get_attr(self, attr_name: str, indices=None) -> list:
            return [getattr(self.venv.single, attr_name) for _ in self._get_indices(indices)]

        def set_attr(self, attr_name: str, value, indices=None) -> None:
            raise InputError(f"the episodes of a vector environment share their configuration: cannot set {attr_name!r} on some")

        def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
            raise InputError(f"the episodes of a vector environment are no separate environments: cannot call {method_name!r}")

        def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
            return [False for _ in self._get_indices(indices)]

    return Sb3HoverVecEnv


def sb3_vec_env(venv: HoverVectorEnv):
    """`venv` (e.g. gymnasium.make_vec("mjheli/Hover-v0", N, vectorization_mode="vector_entry_point")) as an SB3 VecEnv."""
    venv = venv.unwrapped
    if not isinstance(venv, HoverVectorEnv):
        raise InputError(f"sb3_vec_env wraps a HoverVectorEnv (make_vec with vectorization_mode='vector_entry_point'), "
                         f"got {type(venv).__name__}")
    return _adapter()(venv)
