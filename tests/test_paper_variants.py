"""The report's design flown as its simulation evidently flew it (docs/model.md section 17): the
variants' gains against the paper design's, their closed loops, and Table 11.5 against the report."""

from __future__ import annotations

import numpy as np
import pytest

from mjheli.control.design import SAMPLE_TIME, make_design, with_integral_gains
from mjheli.control.linear import linearise, paper_model
from mjheli.control.loop import closed_loop_eigenvalues, closed_loop_matrix
from mjheli.errors import InputError
from mjheli.flights.scenario_table import run_scenarios
from mjheli.physics.params import MODEL_DIR, R50, load_params
from mjheli.physics.state import MEASUREMENT_NAMES

PAPER = make_design("paper")
N = len(PAPER.state_names)
FIRST_ORDER_FLYBAR = load_params(MODEL_DIR / "r50-first-order-flybar.toml")


def test_paper_simulink_is_the_paper_design_with_its_integral_gains_times_the_sample_time():
    variant = make_design("paper-simulink")
    assert np.array_equal(variant.L[:, : N + 1], PAPER.L[:, : N + 1]) and np.array_equal(variant.K, PAPER.K)
    assert np.array_equal(variant.L[:, N + 1 :], PAPER.L[:, N + 1 :] * SAMPLE_TIME)


def test_paper_heading_keeps_only_the_headings_integral_gain():
    variant = make_design("paper-heading")
    psi = N + 1 + MEASUREMENT_NAMES.index("psi")
    assert np.array_equal(variant.L[:, : N + 1], PAPER.L[:, : N + 1]) and np.array_equal(variant.K, PAPER.K)
    assert np.array_equal(variant.L[:, psi], PAPER.L[:, psi])
    others = [column for column in range(N + 1, PAPER.L.shape[1]) if column != psi]
    assert not variant.L[:, others].any()


def test_the_paper_design_is_unchanged():
    assert np.array_equal(make_design("paper").L, PAPER.L) and PAPER.name == "paper"


def test_an_integrator_the_design_lacks_is_refused():
    with pytest.raises(InputError, match="has no integrator on x"):
        with_integral_gains(PAPER, "bad", {"x": 0.0})


def test_the_loop_on_its_own_model_is_the_runtime_loop():
    """closed_loop_matrix on the design's own model equals the one on the same model given as a plant."""
    assert np.array_equal(closed_loop_matrix(PAPER), closed_loop_matrix(PAPER, PAPER.plant))


def test_the_paper_designs_slow_mode_on_our_linearisation():
    """The investigation's figure: on our linearisation the paper design's u integrator leaves a slow
    mode at -0.077 +- 0.290j rad/s; the Simulink gains move the integrators to 50, 50, 33 and 200 s."""
    slowest = closed_loop_eigenvalues(PAPER, linearise(R50))
    slowest = slowest[np.abs(slowest) > 1e-9]
    assert slowest[0].real == pytest.approx(-0.0769, abs=5e-4) and abs(slowest[0].imag) == pytest.approx(0.290, abs=1e-3)


@pytest.mark.parametrize("name", ["paper", "paper-simulink", "paper-heading"])
@pytest.mark.parametrize("model", ["printed", "ours", "ours, first-order flybar"])
def test_every_variant_is_stable_on_every_linear_model(name, model):
    """Every loop mode has a negative real part, except z = 1 exactly (integrators with no gain, and
    the combinations of the paper's seven integrators that no input moves)."""
    plant = {"printed": paper_model(), "ours": linearise(R50), "ours, first-order flybar": linearise(FIRST_ORDER_FLYBAR)}[model]
    s = closed_loop_eigenvalues(make_design(name), plant)
    moving = s[np.abs(s) > 1e-9]
    assert moving.real.max() < -1e-3


@pytest.mark.slow
def test_table_11_5_paper_variants_on_both_plants():
    """The issue's criterion: paper-simulink recovers at least 8 of the 10 cases on both plants; the
    heading-only variant on the first-order flybar comes closest to the report's times."""
    report = {}
    for params, label in ((R50, "r50"), (FIRST_ORDER_FLYBAR, "flybar")):
        for result in run_scenarios(designs=("paper", "paper-simulink", "paper-heading"), params=params):
            report.setdefault((label, result.design, result.plant), []).append(result)
    def recovered(results):
        return [r for r in results if r.time_to_hover_s is not None]

    def mean_difference(results):
        return np.mean([abs(r.time_to_hover_s - r.report_time_s) for r in recovered(results)])

    for label in ("r50", "flybar"):
        for plant in ("mujoco", "reference"):
            assert len(recovered(report[(label, "paper-simulink", plant)])) >= 8
            assert len(recovered(report[(label, "paper", plant)])) <= 3
    heading = report[("flybar", "paper-heading", "mujoco")]
    assert len(recovered(heading)) == 10 and mean_difference(heading) < 1.0
    for key, results in report.items():
        if key != ("flybar", "paper-heading", "mujoco") and recovered(results):
            assert mean_difference(results) > mean_difference(heading)


def test_case_3_settles_as_the_report_says_only_with_the_first_order_flybar():
    """w = 60 m/s: the report's 2 s is met within 0.5 s by the heading-only variant on the
    first-order flybar, not on the second-order one (6.7 s)."""
    times = {}
    for params in (R50, FIRST_ORDER_FLYBAR):
        (result,) = run_scenarios(cases=(3,), plants=("reference",), designs=("paper-heading",), params=params)
        times[params.control_rotor] = result.time_to_hover_s
    assert times["first-order"] == pytest.approx(2.0, abs=0.5)
    assert times["second-order"] > 5.0
