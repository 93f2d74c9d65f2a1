"""A design's linear closed loop on a linear plant: its matrix and its eigenvalues.

The loop is the plant x, the design's Kalman predictor x^ and its integrators x_i, without
saturation and with d = 0:

    x(k+1)   = Phi_p x + Gamma_p u,                  y = H_p x
    x^(k+1)  = Phi x^ + Gamma u + K (y - H x^)        (10.38)
    x_i(k+1) = x_i - H_i,p x                          (10.28)
    u        = -L_x x^ - L_i x_i                      (10.32)

with the plant the design's own model or another one (our linearisation under the report's
design, or the report's model under ours): both measure MEASUREMENT_NAMES, in deviations.
"""

from __future__ import annotations

import numpy as np

from mjheli.control.design import SAMPLE_TIME, ControllerDesign
from mjheli.control.linear import DiscreteModel, LinearModel, discretise


def closed_loop_matrix(design: ControllerDesign, plant: DiscreteModel | None = None) -> np.ndarray:
    """The closed loop's transition matrix on [x; x^; x_i], on `plant` (default: the design's model)."""
    plant = design.plant if plant is None else plant
    model = design.plant
    n, n_i = model.Phi.shape[0], len(design.integrated)
    L_x, L_i = design.L[:, :n], design.L[:, n + 1 :]
    top = np.hstack([plant.Phi, -plant.Gamma @ L_x, -plant.Gamma @ L_i])
    mid = np.hstack([design.K @ plant.H, model.Phi - model.Gamma @ L_x - design.K @ model.H, -model.Gamma @ L_i])
    low = np.hstack([-plant.H[design.integrated], np.zeros((n_i, n)), np.eye(n_i)])
    return np.vstack([top, mid, low])


def closed_loop_eigenvalues(design: ControllerDesign, model: LinearModel | None = None) -> np.ndarray:
    """The loop's eigenvalues on `model` (default the design's own) as continuous-time equivalents
    ln(z) / SAMPLE_TIME [1/s], slowest first (largest real part); an eigenvalue z = 1 (an integrator
    that feeds nothing back, or a combination no input moves) is 0."""
    plant = None if model is None else discretise(model, SAMPLE_TIME)
    z = np.linalg.eigvals(closed_loop_matrix(design, plant)).astype(complex)
    s = np.log(z) / SAMPLE_TIME
    return s[np.lexsort((-np.abs(s.imag), -s.real))]
