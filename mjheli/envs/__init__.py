"""Layer 8, envs: the helicopter as Gymnasium environments for reinforcement learning. Imports
every layer below, and Gymnasium (the `test` and `rl` extras), which `import mjheli` never does.

Importing this package registers the environments (Gymnasium 1.x finds an id only once the module
that registers it was imported, or when the id names it: "mjheli.envs:mjheli/Hover-v0"):

- "mjheli/Hover-v0": `mjheli.envs.hover.HoverEnv`, reach and hold hover at the origin;
- "mjheli/Waypoints-v0": the same with a target point drawn in reset within +-`WAYPOINT_BOX`.

Both run 1500 steps of 20 ms (30 s) at most, and vectorise on the reference model as one compiled
call per step: gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point").
"""

import gymnasium

from mjheli.envs.task import WAYPOINT_BOX, WAYPOINT_POSITION_WEIGHT

MAX_EPISODE_STEPS = 1500  # 30 s of 20 ms steps, the default duration of mjheli.flights.flight.fly

for _id, _kwargs in (("mjheli/Hover-v0", {}),
                     ("mjheli/Waypoints-v0", {"target_box": WAYPOINT_BOX, "position_weight": WAYPOINT_POSITION_WEIGHT})):
    if _id not in gymnasium.registry:  # this file also runs as its own module "mjheli.envs.__init__" (tests/test_layers.py)
        gymnasium.register(_id, entry_point="mjheli.envs.hover:HoverEnv", vector_entry_point="mjheli.envs.vector:HoverVectorEnv",
                           max_episode_steps=MAX_EPISODE_STEPS, kwargs=_kwargs)
