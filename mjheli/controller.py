"""The hover controller at run time: a `ControllerDesign` plus the estimate and the integrators.

Every SAMPLE_TIME call `update(measurement)` with the measured outputs (MEASUREMENT_NAMES:
u, v, w, p, q, r, psi; absolute values) and hold `saturate()` of the returned command until the
next call. The design (gains, models, choices) is `mjheli.design`; this object holds nothing
but the state that changes while flying.
"""

from __future__ import annotations

import numpy as np

from .design import SAMPLE_TIME, ControllerDesign, make_design
from .params import R50, Params
from .state import checked_vector
from .trajectory import MEASUREMENT_NAMES

__all__ = ["SAMPLE_TIME", "HoverController"]

_PSI = MEASUREMENT_NAMES.index("psi")


class HoverController:
    """Discrete LQ + disturbance + integral + Kalman-predictor hover controller (chapter 10).

    Parameters
    ----------
    design : "derived", "paper" or a ControllerDesign
        A registered design name (`mjheli.design.DESIGNS`), made for `params`, or a design.
    params : Params
        Helicopter parameters a named design is made for (ignored for a ready design).

    `estimate` is the predictor's state, absolute (operating point added back), named by
    `estimate_names`; `integrators` the x_i of (10.28).
    """

    def __init__(self, design: str | ControllerDesign = "derived", params: Params = R50):
        self.spec: ControllerDesign = make_design(design, params) if isinstance(design, str) else design
        spec = self.spec
        n = len(spec.state_names)
        self._L_x, self._L_d, self._L_i = spec.L[:, :n], spec.L[:, n], spec.L[:, n + 1 :]
        self._integrated = spec.integrated
        self._operating_outputs = spec.operating_outputs
        self._estimate_offset = spec.estimate_offset
        self.reset()

    # the design's name and parts, for callers that knew the controller before the split
    @property
    def design(self) -> str:
        return self.spec.name

    @property
    def model(self):
        return self.spec.model

    @property
    def plant(self):
        return self.spec.plant

    @property
    def L(self) -> np.ndarray:
        return self.spec.L

    @property
    def K(self) -> np.ndarray:
        return self.spec.K

    @property
    def estimate_names(self) -> tuple[str, ...]:
        return self.spec.state_names

    @property
    def estimate(self) -> np.ndarray:
        return self._x_hat + self._estimate_offset

    @property
    def integrators(self) -> np.ndarray:
        """x_i of (10.28), one per name in `spec.weights.integrated`."""
        return self._x_i.copy()

    def reset(self) -> None:
        """Estimate at the operating point, integrators empty."""
        self._x_hat = np.zeros(len(self.spec.state_names))
        self._x_i = np.zeros(len(self._integrated))
        self._started = False

    def saturate(self, inputs) -> np.ndarray:
        """Clip to the actuator ranges of the design's parameter file (Table 9.1)."""
        limits = self.spec.input_limits
        return np.clip(np.asarray(inputs, dtype=float), limits[:, 0], limits[:, 1])

    def update(self, measurement) -> np.ndarray:
        """One sample: command u(k) (absolute, before saturation) from the state at k.

        Then advances integrators and predictor to k + 1 with y(k) and the saturated u(k).
        With the design's anti-windup the integrators hold while any input saturates
        (conditional integration); otherwise they keep charging during the long saturated
        recoveries of Table 11.5 and overshoot once the helicopter is back near hover.
        """
        spec = self.spec
        y = checked_vector(measurement, MEASUREMENT_NAMES, "measurement") - self._operating_outputs
        y[_PSI] = (y[_PSI] + np.pi) % (2.0 * np.pi) - np.pi  # heading error the short way round
        if spec.starts_from_measurement and not self._started:
            H = spec.plant.H
            self._x_hat = self._x_hat + H.T @ (y - H @ self._x_hat)  # H picks states: H H' = I
        self._started = True
        u_dev = -self._L_x @ self._x_hat - self._L_d * spec.model.K_dist - self._L_i @ self._x_i
        commanded = spec.model.operating_inputs + u_dev
        applied = self.saturate(commanded)
        if not (spec.anti_windup and np.any(applied != commanded)):
            self._x_i = self._x_i - y[self._integrated]  # (10.28)
        self.predict(y, applied - spec.model.operating_inputs)
        return commanded

    def predict(self, y: np.ndarray, u: np.ndarray) -> None:
        """Advance the predictor with output and applied input, both deviations (10.38):
        x^(k+1) = Phi x^(k) + Gamma u(k) + Gamma_d d + K (y(k) - H x^(k)) [+ Gamma_c c(y)].

        c(y) = (-q w + r v, p w - r u, -p v + q u) from the measured velocities and rates, where
        the design feeds them (derived): at u = 14 m/s or w = 60 m/s these products are metres
        per second squared, and a predictor without them explains them away as a wrong roll or
        pitch.
        """
        spec = self.spec
        plant = spec.plant
        innovation = y - plant.H @ self._x_hat
        x_next = plant.Phi @ self._x_hat + plant.Gamma @ u + plant.Gamma_d[:, 0] * spec.model.K_dist + spec.K @ innovation
        if spec.Gamma_coriolis is not None:
            u_b, v_b, w_b, p, q, r, _ = (y + self._operating_outputs).tolist()
            x_next += spec.Gamma_coriolis @ np.array([-q * w_b + r * v_b, p * w_b - r * u_b, -p * v_b + q * u_b])
        self._x_hat = x_next

    def closed_loop_matrix(self) -> np.ndarray:
        """Linear closed loop of plant x, predictor x^ and integrators x_i (no saturation).

        Plant = the design model itself; d = 0. Spectral radius < 1 means the loop is stable,
        apart from the input-invariant integrator combinations of `mjheli.design`.
        """
        plant = self.spec.plant
        n = plant.Phi.shape[0]
        n_i = len(self._integrated)
        H_i = plant.H[self._integrated]
        top = np.hstack([plant.Phi, -plant.Gamma @ self._L_x, -plant.Gamma @ self._L_i])
        mid = np.hstack([self.K @ plant.H, plant.Phi - plant.Gamma @ self._L_x - self.K @ plant.H, -plant.Gamma @ self._L_i])
        low = np.hstack([-H_i, np.zeros((n_i, n)), np.eye(n_i)])
        return np.vstack([top, mid, low])
