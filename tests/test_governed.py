"""The governed design: the derived design with bounded errors, over the default envelope of starts."""

from collections import Counter

import numpy as np
import pytest
from scipy.stats import qmc

from mjheli import R50, trim
from mjheli.control.controller import HoverController
from mjheli.control.design import GOVERNED_FEEDBACK_LIMITS, GOVERNED_INTEGRAL_LIMITS, make_design
from mjheli.control.loop import closed_loop_matrix
from mjheli.flights.batch import fly_batch
from mjheli.flights.closed_loop import MEASURED
from mjheli.flights.flight import SCENARIOS, initial_state
from mjheli.physics.state import MEASUREMENT_NAMES

# The default envelope: offsets from the hover trim of u, v, w, phi, theta, psi, p, q, r.
ENVELOPE_LOW = np.array([-14.0, -8.0, -10.0, -1.2, -1.2, -np.pi, -1.0, -1.0, -1.0])
ENVELOPE_HIGH = np.array([14.0, 8.0, 30.0, 1.2, 1.2, np.pi, 1.0, 1.0, 1.0])


def envelope_starts(count_log2: int, seed: int = 1) -> np.ndarray:
    """2^count_log2 scrambled-Sobol starts in the default envelope, as 16-states."""
    offsets = qmc.scale(qmc.Sobol(9, seed=seed).random_base2(count_log2), ENVELOPE_LOW, ENVELOPE_HIGH)
    starts = np.tile(trim(R50).state, (len(offsets), 1))
    starts[:, 3:12] += offsets
    return starts


def hover_measurement(**offsets: float) -> np.ndarray:
    """The measured outputs at the trim plus `offsets` (names of MEASUREMENT_NAMES)."""
    measurement = initial_state({})[MEASURED]
    for name, value in offsets.items():
        measurement[MEASUREMENT_NAMES.index(name)] += value
    return measurement


def first_command(design: str, measurement: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    controller = HoverController(design)
    return controller.command(measurement), controller.integrators


def test_paper_and_derived_are_unbounded():
    """Their clipping leaves every value as it is: the designs of before, bit for bit."""
    for name in ("paper", "derived"):
        spec = make_design(name)
        assert np.all(spec.feedback_limits == [-np.inf, np.inf])
        assert np.all(spec.integral_limits == [-np.inf, np.inf])


def test_governed_bounds_are_its_data():
    spec = make_design("governed")
    for name, bounds in GOVERNED_FEEDBACK_LIMITS.items():
        assert spec.feedback_limits[spec.state_names.index(name)].tolist() == list(bounds)
    for name, bounds in GOVERNED_INTEGRAL_LIMITS.items():
        assert spec.integral_limits[spec.weights.integrated.index(name)].tolist() == list(bounds)
    unbounded = [name for name in spec.state_names if name not in GOVERNED_FEEDBACK_LIMITS]
    assert all(spec.feedback_limits[spec.state_names.index(name)].tolist() == [-np.inf, np.inf] for name in unbounded)


def test_governed_is_the_derived_design_where_it_is_linear():
    """Same gains, predictor and linear closed loop as derived, and that loop is stable."""
    governed, derived = HoverController("governed"), HoverController("derived")
    assert np.array_equal(governed.L, derived.L) and np.array_equal(governed.K, derived.K)
    loop = closed_loop_matrix(governed.spec)
    assert np.array_equal(loop, closed_loop_matrix(derived.spec))
    assert np.abs(np.linalg.eigvals(loop)).max() < 0.99


def test_within_the_bounds_governed_commands_what_derived_commands():
    """A flight-like sequence of small measurements: command and integrators agree sample by sample."""
    governed, derived = HoverController("governed"), HoverController("derived")
    limits = governed.spec.feedback_limits
    for k in range(50):
        small = 0.5 * np.sin(0.3 * k + np.arange(7))
        small[2] *= 0.2  # climb within its 0.25 m/s
        small[6] *= 0.1  # heading within its 0.1 rad
        measurement = hover_measurement(**dict(zip(MEASUREMENT_NAMES, small)))
        assert np.array_equal(governed.command(measurement), derived.command(measurement))
        assert np.array_equal(governed.integrators, derived.integrators)
        deviation = governed.estimate - governed.spec.estimate_offset
        assert np.all((limits[:, 0] < deviation) & (deviation < limits[:, 1]))


@pytest.mark.parametrize(("name", "large", "bound"), [("u", 14.0, 2.25), ("v", -8.0, -2.25), ("psi", np.pi / 2, 0.1),
                                                       ("w", -10.0, -0.25)])
def test_a_large_error_is_answered_as_if_it_were_at_its_bound(name, large, bound):
    """At the first sample the estimate is the measurement: governed at the large error commands
    what derived commands at the bound."""
    governed, _ = first_command("governed", hover_measurement(**{name: large}))
    derived, _ = first_command("derived", hover_measurement(**{name: bound}))
    np.testing.assert_allclose(governed, derived, rtol=1e-12, atol=1e-12)
    unbounded, _ = first_command("derived", hover_measurement(**{name: large}))
    assert not np.allclose(governed, unbounded)


def test_a_fast_descent_is_not_bounded():
    """Descending (w > 0) the collective answers in full, as in the derived design."""
    measurement = hover_measurement(w=20.0)
    assert np.array_equal(first_command("governed", measurement)[0], first_command("derived", measurement)[0])


def test_integrators_charge_with_the_bounded_error():
    """A 1 m/s climb saturates no input in either design: the w integrator of governed charges
    with 0.5 m/s, the derived one with all of it (x_i -= y, (10.28))."""
    integrated = make_design("governed").weights.integrated
    limits = make_design("governed").input_limits
    for design, charge in (("governed", 0.5), ("derived", 1.0)):
        command, integrators = first_command(design, hover_measurement(w=-1.0))
        assert np.all((limits[:, 0] < command) & (command < limits[:, 1]))
        assert integrators[integrated.index("w")] == pytest.approx(charge, rel=1e-12)


def test_governed_and_derived_fly_in_one_batch():
    """The two share a state set: one compiled batch flies each flight with its own design."""
    starts = envelope_starts(2)
    mixed = fly_batch(starts, 1.0, ["governed", "derived", "governed", "derived"])
    for design, flights in (("governed", [0, 2]), ("derived", [1, 3])):
        alone = fly_batch(starts[flights], 1.0, design)
        assert np.array_equal(mixed.final[flights], alone.final)


@pytest.mark.slow
def test_governed_recovers_from_the_default_envelope():
    """256 Sobol starts (seed 1) on the reference model: at least 98 % reach hover within 30 s,
    none diverges or meets an impossible rotor state."""
    outcomes = Counter(fly_batch(envelope_starts(8), 30.0, "governed").outcome)
    assert outcomes["hover"] >= 0.98 * 256
    assert outcomes["diverged"] == 0 and outcomes["rotor"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("plant", ["reference", "mujoco"])
def test_governed_is_faster_than_the_report_in_table_11_5(plant):
    """Every case reaches hover before the report's time; the reference model cannot start case 5
    (theta = pi/2 is its Euler singularity), so it flies the other nine."""
    cases = [case for case in SCENARIOS if plant == "mujoco" or case != 5]
    starts = np.array([initial_state(SCENARIOS[case].offsets) for case in cases])
    result = fly_batch(starts, 30.0, "governed", plant=plant)
    assert result.outcome == ("hover",) * len(cases)
    assert np.all(result.time_to_hover < [SCENARIOS[case].report_time_s for case in cases])
