"""`HoverEnv`: the R-50 as a Gymnasium environment, to reach and hold hover (or a target point).

One step flies the action for one 20 ms controller sample (`mjheli.control.design.SAMPLE_TIME`) of
plant steps, held like the hover controller's command. Observation, reward and termination are
those of `mjheli.envs.task` (its docstring gives them in full); the episode is truncated by the
registration's max_episode_steps (`mjheli.envs`).
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium
import numpy as np

from mjheli.campaigns.envelope import Envelope
from mjheli.conditions.flight_conditions import Conditions, air_at
from mjheli.conditions.sensors import SensorSpec
from mjheli.control.design import SAMPLE_TIME
from mjheli.control.trim import trim
from mjheli.envs import task
from mjheli.errors import InputError, MjheliError
from mjheli.flights.flight import in_hover
from mjheli.physics.params import R50, Params
from mjheli.physics.state import WIND_SIZE, Z, checked_number
from mjheli.plants.registry import make_plant

# Where the environments start by default: 100 m up, so that the ground lies beyond the MAX_OFFSET box
# (Table 11.5's starts descend at up to 30 m/s, and would meet ground 10 m down within a second).
DEFAULT_CONDITIONS = Conditions(height=100.0)


def checked_conditions(conditions) -> Conditions:
    """Conditions the environments fly in: steady wind (with its profile over height) and the ground."""
    if not isinstance(conditions, Conditions):
        raise InputError(f"conditions must be an mjheli.conditions.flight_conditions.Conditions, got {type(conditions).__name__}")
    if conditions.turbulence is not None or conditions.servos is not None:
        raise InputError("the environments fly in steady wind with instant actuators: give Conditions without turbulence "
                         "and servos (fly those with mjheli.flights.mission.fly_mission)")
    return conditions


def checked_sensors(sensors) -> SensorSpec | None:
    if sensors is not None and not (isinstance(sensors, SensorSpec) and sensors.ideal):
        raise InputError("the environments observe the true state: give sensors=None or an ideal SensorSpec() "
                         "(real sensors need the navigation filter of mjheli.flights.mission, not in the environments yet)")
    return sensors


def steady_air(conditions: Conditions, z: float) -> np.ndarray:
    """The air's motion (WIND_SIZE) at NED height z: the steady wind there."""
    return air_at(conditions, np.zeros(WIND_SIZE), z)


class HoverEnv(gymnasium.Env):
    """The R-50 on the `plant` ("reference" or "mujoco") with `params`, flying in `conditions`
    (steady wind only; default `DEFAULT_CONDITIONS`, still air 100 m up), its start drawn from
    `envelope` (default: Table 11.5's span, `Envelope()`) and its target from +-`target_box` [m]
    about the origin (Hover-v0: the origin itself), rewarded `position_weight` per m from it.

    Actions: Box(-1, 1, (4,)), u_lat, u_long, u_col, u_ped affinely onto `params.input_limits`.
    Observations: `OBSERVATION_NAMES` within +-`OBSERVATION_BOUNDS` (see `mjheli.envs.task`).
    reset(options=...) takes "envelope" (an Envelope for this episode), "start" (offsets from the
    hover trim by state name, as `mjheli.flights.flight.initial_state`) and "target" (NED [m]).
    info: "in_hover" each step, and "termination" (why) when an episode is terminated.
    """

    metadata: ClassVar[dict] = {"render_modes": []}
    OBSERVATION_NAMES = task.OBSERVATION_NAMES
    OBSERVATION_BOUNDS = task.OBSERVATION_BOUNDS

    def __init__(self, plant: str = "reference", params: Params = R50, conditions: Conditions | None = None,
                 sensors: SensorSpec | None = None, envelope: Envelope | None = None,
                 target_box=task.NO_TARGET_BOX, position_weight: float = task.HOVER_POSITION_WEIGHT):
        self.plant = make_plant(plant, params)
        self.params = params
        self.conditions = checked_conditions(DEFAULT_CONDITIONS if conditions is None else conditions)
        self.sensors = checked_sensors(sensors)
        self.envelope = task.checked_envelope(Envelope() if envelope is None else envelope)
        self.target_box = task.checked_box(target_box)
        self.position_weight = checked_number(position_weight, "position_weight")
        if self.position_weight < 0.0:
            raise InputError(f"position_weight is a penalty per m and must not be negative, got {position_weight!r}")
        lowest = max(self.envelope.start.get("z", (0.0, 0.0))[1], self.target_box[2])
        if lowest >= self.conditions.height:
            raise InputError(f"the envelope's starts and the target box reach z = {lowest:g} m, the ground at "
                             f"Conditions.height = {self.conditions.height:g} m: start higher or narrow them")
        self.steps_per_action = round(SAMPLE_TIME / self.plant.timestep)
        trimmed = trim(params)
        self.trim_state = trimmed.state
        self.trim_action = task.to_actions(trimmed.inputs, params.input_limits)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.observation_space = gymnasium.spaces.Box(-task.OBSERVATION_BOUNDS, task.OBSERVATION_BOUNDS, dtype=np.float32)
        self.target = np.zeros(3)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        start, self.target = task.episode_start(self.np_random, options, self.envelope, self.target_box, self.trim_state,
                                                self.params, self.conditions.height)
        self.plant.reset(start)
        return self._observation(), {"in_hover": bool(in_hover(start[np.newaxis])[0])}

    def step(self, action):
        action = task.checked_actions(action, (4,))
        state = self.plant.state
        failure = ""
        try:
            self.plant.set_wind(steady_air(self.conditions, float(state[Z])))
            self.plant.step(task.to_inputs(action, self.params.input_limits), n=self.steps_per_action)
        except MjheliError as error:  # the plant keeps its last good state
            failure = f"the {self.plant.name} plant failed: {error}"
        states = self.plant.state[np.newaxis]
        reason = failure or task.out_of_bounds(states, self.target[np.newaxis], self.conditions.height)[0]
        terminated = bool(reason)
        reward = task.rewards(states, self.target[np.newaxis], action[np.newaxis], self.trim_action, self.position_weight,
                              [terminated])[0]
        info = {"in_hover": bool(in_hover(states)[0])}
        if terminated:
            info["termination"] = reason
        return self._observation(), float(reward), terminated, False, info

    def _observation(self) -> np.ndarray:
        return task.observe(self.plant.state[np.newaxis], self.target[np.newaxis])[0]
