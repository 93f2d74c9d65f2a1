"""A controller of one's own for mjheli: `mjheli fly --controller examples/my_controller.py:Mine`.

It asks the built-in derived design through the controller interface, so it flies as the design
does; put your own law in `update`. The observation is mjheli.OBSERVATION_NAMES: x y z [m, NED],
u v w [m/s, body], phi theta psi [rad], p q r [rad/s, body]; return u_lat, u_long, u_col [rad]
and u_ped [N, or rad with a blade-element tail rotor], absolute.
"""

import numpy as np

import mjheli


class Mine:
    sample_time = 0.02  # s: update is called every 20 ms
    name = "mine"  # what the summary, the tables and the recording call it

    def __init__(self, params):  # the helicopter's parameters (--params)
        self.inner = mjheli.HoverController("derived", params)

    def reset(self):  # before each flight
        self.inner.reset()

    def update(self, t, observation):
        return np.asarray(self.inner.update(t, observation))
