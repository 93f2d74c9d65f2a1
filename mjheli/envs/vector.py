"""`HoverVectorEnv`: N `HoverEnv`s on the reference model, stepped as a batch in one compiled call.

Each step advances every running episode by the reference model's own RK4 kernel
(`mjheli.plants.reference.rk4_steps`) in a `prange` over the episodes; observation, reward and
termination are `mjheli.envs.task`'s, on the whole batch. Episodes reset automatically in
Gymnasium 1.x's default mode, next-step (`AutoresetMode.NEXT_STEP`): the step that ends an
episode returns its last observation, and the next step resets it (its action is ignored),
returning the new episode's first observation with reward 0. Episode i of a seed s draws like
a `HoverEnv` reset with seed s + i, so that the batch agrees with N single environments.
"""

from __future__ import annotations

import math
from typing import ClassVar

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector.utils import batch_space
from gymnasium.vector.vector_env import AutoresetMode
from numba import prange

from mjheli.envs import task
from mjheli.envs.hover import HoverEnv, steady_air
from mjheli.errors import InputError, MjheliError
from mjheli.flights.flight import in_hover
from mjheli.physics.compiled import OK, parallel_kernel
from mjheli.physics.state import N_STATES, WIND_SIZE
from mjheli.plants.reference import MAX_EULER_TURN_PER_STEP, ReferenceModel, rk4_steps


@parallel_kernel
def step_batch(pv, states, inputs, winds, running, h, n, max_turn, statuses, done, failed):
    """`rk4_steps` of n steps for every running episode i (states[i] advanced in place), its status
    and the steps it did into statuses[i] and done[i], its failing state into failed[i]."""
    for i in prange(states.shape[0]):
        statuses[i], done[i] = OK, 0
        if running[i]:
            statuses[i], done[i] = rk4_steps(pv, True, states[i], inputs[i], winds[i], math.inf, h, n, max_turn, failed[i])


class HoverVectorEnv(gymnasium.vector.VectorEnv):
    """`num_envs` episodes of `HoverEnv(**kwargs)` on the reference model (the only plant it batches),
    truncated after `max_episode_steps` steps as Gymnasium's TimeLimit truncates a single one."""

    metadata: ClassVar[dict] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None, **kwargs):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise InputError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        if kwargs.get("plant", "reference") != "reference":
            raise InputError(f"the vector environment batches the reference model only, got plant={kwargs['plant']!r}; "
                             "vectorise the MuJoCo plant with vectorization_mode='sync' or 'async'")
        if max_episode_steps is not None and (isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int)
                                              or max_episode_steps < 1):
            raise InputError(f"max_episode_steps must be a whole number >= 1 or None, got {max_episode_steps!r}")
        self.single = HoverEnv(**kwargs)  # the configuration, checked once; its plant turns failures into messages
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.single_action_space = self.single.action_space
        self.single_observation_space = self.single.observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._rngs = [seeding.np_random()[0] for _ in range(self.num_envs)]
        self._states = np.tile(self.single.trim_state, (self.num_envs, 1))
        self._targets = np.zeros((self.num_envs, 3))
        self._elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._winds = np.zeros((self.num_envs, WIND_SIZE))
        self._failed = np.zeros((self.num_envs, N_STATES))
        self._statuses = np.zeros(self.num_envs, dtype=np.int64)
        self._done = np.zeros(self.num_envs, dtype=np.int64)

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Reset every episode (or those of options["reset_mask"]); seeds as `SyncVectorEnv` takes them."""
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise InputError(f"give one seed per episode ({self.num_envs}), got {len(seeds)}")
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)))
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
            raise InputError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},), got {mask!r}")
        for i in np.flatnonzero(mask):
            if seeds[i] is not None:  # else the episode's generator goes on, as a single environment's does
                self._rngs[i] = seeding.np_random(seeds[i])[0]
            self._reset_one(i, options)
        self._autoreset[mask] = False
        return task.observe(self._states, self._targets), self._infos()

    def step(self, actions):
        actions = task.checked_actions(actions, (self.num_envs, 4))
        resetting = self._autoreset.copy()
        for i in np.flatnonzero(resetting):
            self._reset_one(i, None)
        running = ~resetting
        if not self.single.conditions.still_air:
            for i in np.flatnonzero(running):
                self._winds[i] = steady_air(self.single.conditions, float(self._states[i, 2]))
        single = self.single
        step_batch(single.params.vector, self._states, task.to_inputs(actions, single.params.input_limits), self._winds, running,
                   single.plant.timestep, single.steps_per_action, MAX_EULER_TURN_PER_STEP, self._statuses, self._done, self._failed)
        reasons = task.out_of_bounds(self._states, self._targets, single.conditions.height)
        for i in np.flatnonzero(self._statuses != OK):
            reasons[i] = self._failure(i)
        terminated = np.array([bool(reason) for reason in reasons]) & running
        rewards = task.rewards(self._states, self._targets, actions, single.trim_action, single.position_weight, terminated)
        rewards[resetting] = 0.0
        self._elapsed[running] += 1
        truncated = running & (self._elapsed >= self.max_episode_steps) if self.max_episode_steps else np.zeros(self.num_envs, bool)
        self._autoreset = terminated | truncated
        infos = self._infos()
        if terminated.any():
            infos["termination"] = np.where(terminated, np.array(reasons, dtype=object), None)
            infos["_termination"] = terminated
        return task.observe(self._states, self._targets), rewards, terminated, truncated, infos

    def _infos(self) -> dict:
        """Gymnasium's vector info: each key's values, and under "_key" which episodes have one."""
        return {"in_hover": in_hover(self._states), "_in_hover": np.ones(self.num_envs, dtype=bool)}

    def _reset_one(self, i: int, options) -> None:
        single = self.single
        self._states[i], self._targets[i] = task.episode_start(self._rngs[i], options, single.envelope, single.target_box,
                                                               single.trim_state, single.params, single.conditions.height)
        self._elapsed[i] = 0

    def _failure(self, i: int) -> str:
        """The message of episode i's failure, as its `HoverEnv` words it: the reference model's error
        at the time it reached (the same sum of steps)."""
        plant: ReferenceModel = self.single.plant
        plant.reset(self._states[i])
        steps = int(self._elapsed[i]) * self.single.steps_per_action + int(self._done[i])
        try:
            plant.adopt(self._states[i], steps, int(self._statuses[i]), self._failed[i])
        except MjheliError as error:
            return f"the {plant.name} plant failed: {error}"
        raise AssertionError(f"status {self._statuses[i]} is no failure")
