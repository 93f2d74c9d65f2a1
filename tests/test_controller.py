"""The hover controller: gains against the report's recursion, stability, predictor, limits."""

import numpy as np
import pytest

import mjheli.control.design as design_module
from mjheli import R50, ReferenceModel, trim
from mjheli.control.controller import HoverController
from mjheli.control.design import DESIGNS, ControllerDesign, augmented_system, make_design, predictor_gain
from mjheli.control.loop import closed_loop_matrix
from mjheli.flights.flight import SCENARIOS, fly, initial_state, make_plant, saturation_share
from mjheli.physics.state import MEASUREMENT_NAMES, STATE_NAMES

MEASURED = [STATE_NAMES.index(name) for name in MEASUREMENT_NAMES]


@pytest.fixture(scope="module", params=["paper", "derived"])
def controller(request):
    return HoverController(request.param)


def test_gain_matches_the_reports_2000_step_riccati_recursion(controller):
    """riccaticontrol.m: L = (Q2 + G'SG)^-1 G'S Phi, S = Q1 + Phi'S(Phi - G L), 2000 times from S = I."""
    Phi, Gamma = augmented_system(controller.plant, controller.spec.weights.integrated)
    w = controller.spec.weights
    Q1 = np.diag(np.concatenate([w.Q1s, [w.Q1d], w.Q1i]))
    Q2 = np.diag(w.Q2)
    S = np.eye(len(Q1))
    for _ in range(2000):
        L = np.linalg.solve(Q2 + Gamma.T @ S @ Gamma, Gamma.T @ S @ Phi)
        S = Q1 + Phi.T @ S @ (Phi - Gamma @ L)
    assert np.abs(L - controller.L).max() <= 1e-4 * np.abs(controller.L).max()


def test_closed_loop_spectral_radius(controller):
    """Plant + predictor + integrators on the design model. The derived loop is strictly
    stable; the paper's seven integrators leave three input-invariant combinations at exactly 1
    (the integrals of p, q, r duplicate phi, theta, psi), the rest strictly inside."""
    magnitudes = np.sort(np.abs(np.linalg.eigvals(closed_loop_matrix(controller.spec))))[::-1]
    if controller.design == "derived":
        assert magnitudes[0] < 0.99
    else:
        assert magnitudes[:3] == pytest.approx(1.0, abs=1e-9)
        assert magnitudes[3] < 0.999


def test_measurement_noise_regularisation_is_negligible(monkeypatch):
    paper = HoverController("paper")
    monkeypatch.setattr(design_module, "MEASUREMENT_NOISE_FLOOR", 1e-14)
    K_smaller = predictor_gain(paper.plant, paper.spec.weights.R_ex, paper.spec.weights.R_ey)
    assert np.abs(K_smaller - paper.K).max() <= 1e-6 * np.abs(paper.K).max()


@pytest.mark.parametrize("design", sorted(DESIGNS))
def test_saturation_is_table_9_1(design):
    assert R50.input_limits.tolist() == [[-0.175, 0.175], [-0.175, 0.175], [0.0, 0.175], [-52.0, 52.0]]
    controller = HoverController(design)
    clipped = controller.saturate([1.0, -1.0, -0.01, 100.0])
    assert clipped.tolist() == [0.175, -0.175, 0.0, 52.0]
    inside = [0.1, -0.1, 0.1, 10.0]
    assert controller.saturate(inside).tolist() == inside


@pytest.mark.slow
def test_wider_limits_in_the_parameter_file_change_the_saturation():
    """The saturation is the parameter file's: a wider pedal range lets 60 N through, and a
    flight from case 6 (psi = pi/2) then clips the pedal less often."""
    wider = R50.replace(u_ped_min=-80.0, u_ped_max=80.0)
    controller = HoverController("derived", wider)
    assert controller.saturate([0.0, 0.0, 0.1, 60.0])[3] == 60.0
    assert HoverController("derived").saturate([0.0, 0.0, 0.1, 60.0])[3] == 52.0
    start = initial_state(SCENARIOS[6].offsets)
    narrow = saturation_share(fly(make_plant("reference"), HoverController("derived"), start, duration=2.0))
    wide = saturation_share(fly(make_plant("reference", wider), controller, start, duration=2.0))
    assert narrow["u_ped"] > 0.0 and wide["u_ped"] < narrow["u_ped"]


def test_designs_are_frozen_data_and_the_runtime_holds_only_the_estimate():
    for name in DESIGNS:
        spec = make_design(name)
        assert isinstance(spec, ControllerDesign) and spec.name == name
        with pytest.raises(AttributeError):
            spec.L = None
        controller = HoverController(spec)
        assert controller.spec is spec and controller.design == name
    assert make_design("derived").anti_windup and not make_design("paper").anti_windup


def test_predictor_converges_to_the_reference_state_open_loop():
    """From an estimate at the trim, the predictor finds a roll/pitch offset it cannot measure,
    while small open-loop inputs excite the helicopter."""
    derived = HoverController("derived")
    hover = trim()
    model = ReferenceModel()
    start = hover.state.copy()
    start[STATE_NAMES.index("phi")] += 0.01
    start[STATE_NAMES.index("theta")] -= 0.01
    model.reset(start)
    names = [STATE_NAMES.index(name) for name in derived.estimate_names]
    initial_error = np.abs(derived.estimate - start[names]).max()
    for k in range(100):  # 2 s
        wiggle = 1e-3 * np.array([np.sin(3 * k * 0.02), np.cos(2 * k * 0.02), 0.0, 0.0])
        derived.predict(model.state[MEASURED] - derived.spec.operating_outputs, wiggle)
        model.step(hover.inputs + wiggle, n=20)
    error = np.abs(derived.estimate - model.state[names])
    assert initial_error == pytest.approx(0.01, rel=0.01)
    assert error.max() < 0.02 * initial_error


def test_integrators_hold_while_saturated():
    """Anti-windup (derived): in a sample whose command saturates, x_i does not change."""
    derived = HoverController("derived")
    hover = trim()
    model = ReferenceModel()
    start = hover.state.copy()
    start[STATE_NAMES.index("w")] += 10.0  # descending fast: collective saturates at its top
    model.reset(start)
    saturated_samples = 0
    for _ in range(50):
        before = derived.integrators
        command = derived.command(model.state[MEASURED])
        applied = derived.saturate(command)
        if np.any(applied != command):
            saturated_samples += 1
            assert np.array_equal(derived.integrators, before)
        else:
            assert not np.array_equal(derived.integrators, before)
        model.step(applied, n=20)
    assert saturated_samples >= 5


def test_paper_design_matches_the_report_setup():
    paper = HoverController("paper")
    assert paper.model.K_dist == -0.1226 and not paper.spec.anti_windup
    assert paper.model.operating_inputs.tolist() == [0.0, 0.0, 0.1026, 0.0]
    assert paper.spec.weights.integrated == MEASUREMENT_NAMES


def test_lq_kalman_and_zero_order_hold_are_python_controls():
    """mjheli solves them with scipy (python-control costs a second of import time); the same
    algorithms as python-control's dlqr, dlqe and sample_system, checked here to 1e-12."""
    import control

    from mjheli.control.design import discrete_lqr
    from mjheli.control.linear import zero_order_hold

    spec = make_design("derived")
    model, plant = spec.model, spec.plant
    sampled = control.sample_system(control.ss(model.A, np.hstack([model.B, model.B_d]), model.C, 0.0), 0.02, method="zoh")
    Phi, Gamma = zero_order_hold(model.A, np.hstack([model.B, model.B_d]), 0.02)
    np.testing.assert_allclose(Phi, sampled.A, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Gamma, sampled.B, rtol=0, atol=1e-12)
    Q, R = np.diag(spec.weights.Q1s), np.diag(spec.weights.Q2)
    L, S = discrete_lqr(plant.Phi, plant.Gamma, Q, R)
    L_control, S_control, _ = control.dlqr(plant.Phi, plant.Gamma, Q, R)
    np.testing.assert_allclose(L, L_control, rtol=1e-12, atol=1e-12 * np.abs(L).max())
    np.testing.assert_allclose(S, S_control, rtol=1e-12, atol=1e-12 * np.abs(S).max())
    R_ex, R_ey = np.diag(spec.weights.R_ex), np.diag(spec.weights.R_ey)
    K_control, _, _ = control.dlqe(plant.Phi, np.eye(len(R_ex)), plant.H, R_ex, R_ey)
    np.testing.assert_allclose(predictor_gain(plant, spec.weights.R_ex, spec.weights.R_ey), K_control, rtol=1e-12, atol=1e-12)
