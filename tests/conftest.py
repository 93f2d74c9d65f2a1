"""Shared test set-up: hypothesis profiles and the location of the shared reference data.

Hypothesis profiles: "ci" is deterministic (derandomized, a fixed number of examples, no
deadline) and is what CI selects with ``HYPOTHESIS_PROFILE=ci``; without the variable the
"dev" profile is loaded (random, fewer examples, no deadline either: the first call of a
rotor model warms caches and would trip a deadline spuriously).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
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

# The repository and its sibling shared/ folder (CI: a fresh clone with shared/ beside it,
# here /work/main -> /work/shared).
REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DIR = Path(__file__).resolve().parents[2] / "shared"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared/ folder beside the repository (not checked here: a test that needs a file
    from it must fail, not skip or error, when the file is missing)."""
    return SHARED_DIR
