"""Bounded errors as data of a design: the regulator's and the integrators' limits."""

import numpy as np

from mjheli.design import make_design


def test_paper_and_derived_are_unbounded():
    """Their clipping leaves every value as it is: the designs of before, bit for bit."""
    for name in ("paper", "derived"):
        spec = make_design(name)
        assert np.all(spec.feedback_limits == [-np.inf, np.inf])
        assert np.all(spec.integral_limits == [-np.inf, np.inf])
