"""The linearisation against the non-linear reference model and the report's (8.64)-(8.67)."""

import numpy as np
import pytest

from mjheli import ReferenceModel, trim
from mjheli.control.linear import (
    DERIVED_STATES,
    PAPER_STATES,
    discretise,
    flapping_held_jacobian,
    linearise,
    paper_model,
)
from mjheli.physics.state import INPUT_NAMES, N_STATES, U_COL, U_PED, V

RIGID = PAPER_STATES[:9]


@pytest.fixture(scope="module")
def derived():
    return linearise()


@pytest.fixture(scope="module")
def held():
    return flapping_held_jacobian()


def test_jacobian_is_insensitive_to_halving_the_step(derived):
    halved = linearise(step_scale=0.5)
    assert np.abs(halved.A - derived.A).max() <= 1e-7 * np.abs(derived.A).max()
    assert np.abs(halved.B - derived.B).max() <= 1e-7 * np.abs(derived.B).max()


def test_trim_is_an_equilibrium_of_the_linear_model(derived):
    assert derived.state_names == DERIVED_STATES
    assert abs(derived.K_dist) < 1e-9  # no disturbance left at the true trim
    model = ReferenceModel()
    report_point = np.zeros(N_STATES)
    v_dot = model.derivatives(report_point, paper_model().operating_inputs)[V]
    assert v_dot == pytest.approx(-0.0616, abs=5e-5)  # MODEL.md 12.3: the model's own K_dist


@pytest.mark.parametrize("input_name, amplitude", [("u_lat", 1e-3), ("u_long", 1e-3), ("u_col", 1e-3), ("u_ped", 0.1)])
def test_linear_step_response_matches_reference_model(derived, input_name, amplitude):
    """0.5 s after a small input step, each clearly excited state (peak > 1 % of the largest)
    of the linear model is within 2 % of its peak of the non-linear model."""
    hover = trim()
    j = INPUT_NAMES.index(input_name)
    step = np.zeros(4)
    step[j] = amplitude
    sampled = discretise(derived, 0.001)
    model = ReferenceModel()
    model.reset(hover.state)
    x = np.zeros(len(DERIVED_STATES))
    nonlinear, linear = [], []
    for _ in range(500):
        nonlinear.append(model.step(hover.inputs + step)[3:] - hover.state[3:])
        x = sampled.Phi @ x + sampled.Gamma @ step
        linear.append(x)
    nonlinear, linear = np.array(nonlinear)[:, :9], np.array(linear)[:, :9]  # u ... r
    peak = np.abs(nonlinear).max(axis=0)
    excited = peak > 0.01 * peak.max()
    error = np.abs(nonlinear - linear).max(axis=0)
    assert np.all(error[excited] <= 0.02 * peak[excited]), dict(zip(DERIVED_STATES, error / peak))


def test_paper_model_has_the_published_entries():
    model = paper_model()
    A, B = model.A, model.B
    i = PAPER_STATES.index
    assert A[i("p"), i("beta_1s")] == 260.7 and A[i("q"), i("beta_1c")] == 83.54
    assert A[i("beta_1s"), i("beta_1s")] == pytest.approx(-1 / 0.078)
    assert B[i("w"), U_COL] == -229.6 and B[i("r"), U_PED] == 0.2723
    assert np.count_nonzero(A) == 13 and np.count_nonzero(B) == 6
    assert model.C.shape == (7, 11) and model.B_d[i("v"), 0] == 1.0


def test_report_errors_against_our_physics(held):
    """MODEL.md 12, items 2-5: the entries the report got wrong, by how much."""
    A, B = held
    report = paper_model()
    i = PAPER_STATES.index
    hover_thrust = 44.3840 * 9.81  # T = m g at the trim, to 0.01 %
    # item 5: roll/pitch moment per flapping = T h_m / I, the report used T = m g + 520.4
    assert A[i("p"), i("beta_1s")] == pytest.approx(hover_thrust * 0.2 / 1.46680, rel=2e-3)  # 59.4
    assert A[i("q"), i("beta_1c")] == pytest.approx(hover_thrust * 0.2 / 4.57667, rel=2e-3)  # 19.0
    assert report.A[i("p"), i("beta_1s")] / A[i("p"), i("beta_1s")] == pytest.approx(4.39, rel=0.01)
    assert report.A[i("q"), i("beta_1c")] / A[i("q"), i("beta_1c")] == pytest.approx(4.39, rel=0.01)
    # item 2: heave per collective = -(dT/dtheta_0)/m = -5645/44.384, the report -229.6
    assert B[i("w"), U_COL] == pytest.approx(-5645 / 44.384, rel=1e-3)
    # items 2-3: the drag torque's pieces are doubled (Q = 6.53 instead of 3.28 N m; slope 10190)
    assert report.A[i("p"), i("beta_1c")] / A[i("p"), i("beta_1c")] == pytest.approx(1.99, rel=0.01)
    assert report.A[i("q"), i("beta_1s")] / A[i("q"), i("beta_1s")] == pytest.approx(1.99, rel=0.01)
    assert report.B[i("v"), U_COL] / B[i("v"), U_COL] == pytest.approx(10190 / 5645, rel=0.01)


def test_report_agrees_on_the_rest(held):
    """Every other rigid-body entry agrees within 0.5 % (the report prints 4 digits); where the
    report has 0 ours is below 0.07, except the heave damping A[w, w] the report leaves out."""
    A, B = held
    report = paper_model()
    i = PAPER_STATES.index
    wrong = {("p", "beta_1s"), ("q", "beta_1c"), ("p", "beta_1c"), ("q", "beta_1s")}
    for r, row in enumerate(RIGID):
        for c, col in enumerate(PAPER_STATES):
            ours, theirs = A[r, c], report.A[r, c]
            if (row, col) in wrong:
                continue
            if (row, col) == ("w", "w"):
                assert ours == pytest.approx(-0.680, abs=0.005) and theirs == 0.0
            elif theirs:
                assert ours == pytest.approx(theirs, rel=5e-3), (row, col)
            else:
                assert abs(ours) < 0.07, (row, col, ours)  # e.g. A[w, phi] = -g sin(phi_trim)
    for r, row in enumerate(RIGID):
        for j, name in enumerate(INPUT_NAMES):
            ours, theirs = B[r, j], report.B[i(row), j]
            if (row, name) in {("w", "u_col"), ("v", "u_col")}:
                continue
            assert ours == pytest.approx(theirs, rel=5e-3, abs=1e-9), (row, name)


def test_flapping_lag_dc_gain_and_time_constant(derived):
    """MODEL.md 12.4: the report's flapping lag beta' = -beta/0.078 + u has DC gain 0.078; ours
    (flybar + mixer + algebraic main rotor) follows the swash plate with unit gain."""
    flybar = slice(DERIVED_STATES.index("beta_CR1s"), None)
    A_ff, B_f = derived.A[flybar, flybar], derived.B[flybar]
    steady = -np.linalg.solve(A_ff, B_f)  # flybar at rest under unit cyclic, body held still
    k_mr, k_cr = 0.2, 0.8
    assert k_mr + k_cr * steady[0, 0] == pytest.approx(1.0, abs=1e-3)  # A_MR per u_lat (p' feeds the flybar: 1e-4)
    assert k_mr - k_cr * steady[1, 1] == pytest.approx(1.0, abs=1e-3)  # B_MR per u_long
    report = paper_model()
    i = PAPER_STATES.index("beta_1s")
    assert -report.B[i, 0] / report.A[i, i] == pytest.approx(0.078)
    slow = np.sort(np.abs(np.linalg.eigvals(A_ff).real))[0]
    assert 1 / slow == pytest.approx(0.0647, rel=0.01)  # report: 0.078 s
