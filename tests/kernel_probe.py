"""Prints, as JSON, kernel results at seeded random states: run by tests/test_compiled.py once
compiled and once with NUMBA_DISABLE_JIT=1, which must agree to 1e-12."""

from __future__ import annotations

import json

import numpy as np

import mjheli
from mjheli.physics import rotor
from mjheli.physics.compiled import JIT_DISABLED


def main() -> None:
    rng = np.random.default_rng(835)
    hover = mjheli.trim()
    outputs, derivatives, references, mujocos = [], [], [], []
    model = mjheli.ReferenceModel()
    for _ in range(40):
        state = hover.state.copy()
        state[3:6] += rng.uniform(-8, 8, 3)
        state[6:9] += rng.uniform(-0.5, 0.5, 3)
        state[9:12] += rng.uniform(-1, 1, 3)
        inputs = np.clip(hover.inputs + rng.uniform(-0.05, 0.05, 4) * [1, 1, 1, 200], *mjheli.R50.input_limits.T)
        out = rotor.evaluate_rotor(
            mjheli.R50, u=state[3], v=state[4], w=state[5], p=state[9], q=state[10], r=state[11], beta_CR1s=state[12],
            beta_CR1c=state[13], beta_1s=state[16], beta_1c=state[17], r_fb=state[18],
            u_lat=inputs[0], u_long=inputs[1], u_col=inputs[2], u_ped=inputs[3],
        )
        outputs.append([*out.force, *out.torque, *out.main_rotor, out.A_MR, out.B_MR, out.T_TR, out.Q])
        derivatives.append(model.derivatives(state, inputs).tolist())
    for _ in range(3):
        state = hover.state.copy()
        state[3:6] += rng.uniform(-2, 2, 3)
        state[6:9] += rng.uniform(-0.2, 0.2, 3)
        for plant, rows in ((mjheli.ReferenceModel(), references), (mjheli.MujocoPlant(), mujocos)):
            plant.reset(state)
            rows.extend(plant.step(hover.inputs, 20).tolist() for _ in range(50))
    print(json.dumps(dict(jit_disabled=JIT_DISABLED, rotor=outputs, derivatives=derivatives,
                          reference_1s=references, mujoco_1s=mujocos)))


if __name__ == "__main__":
    main()
