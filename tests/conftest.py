"""Shared test set-up: hypothesis profiles.

Hypothesis profiles: "ci" is deterministic (derandomized, a fixed number of examples, no
deadline) and is what CI selects with ``HYPOTHESIS_PROFILE=ci``; without the variable the
"dev" profile is loaded (random, fewer examples, no deadline either: the first call of a
rotor model warms caches and would trip a deadline spuriously).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    max_examples=100,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.register_profile("dev", max_examples=50, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))
