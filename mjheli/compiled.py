"""How mjheli compiles its physics: numba's `njit`, cached in a user-writable directory.

Every kernel of the physics (rotor, rigid body, integrators, controller, flights) is a plain
scalar function decorated with `kernel`; the Python API calls the very same functions, so there
is one source of each equation. With ``NUMBA_DISABLE_JIT=1`` they run as ordinary Python (the
tests run the agreement checks both ways).

Compiled code is cached on disk once per machine, in ``$MJHELI_CACHE_DIR`` or else
``$XDG_CACHE_HOME/mjheli`` (``~/.cache/mjheli``), never inside site-packages. Status codes let
kernels report failures without raising, which native code (the MuJoCo callback) cannot do.
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """Where compiled kernels are cached."""
    explicit = os.environ.get("MJHELI_CACHE_DIR")
    if explicit:
        return Path(explicit)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "mjheli"


# numba reads its cache directory when it is imported: set it first (a user's own setting wins).
os.environ.setdefault("NUMBA_CACHE_DIR", str(cache_dir() / "numba"))

import numba  # noqa: E402

JIT_DISABLED = bool(numba.config.DISABLE_JIT)

# Status codes of the kernels (0: fine).
OK = 0
ROTOR_DID_NOT_CONVERGE = 1  # thrust/inflow solve failed: an impossible stage state
NOT_FINITE = 2  # the state left the finite numbers
EULER_SINGULAR = 3  # the reference model's Euler angles are too close to theta = +-pi/2


def kernel(function):
    """A physics kernel: nopython, cached, IEEE arithmetic (x / 0 is inf or nan, never an exception)."""
    return numba.njit(cache=True, error_model="numpy")(function)


def parallel_kernel(function):
    """A kernel whose `numba.prange` loops run on all cores."""
    return numba.njit(cache=True, error_model="numpy", parallel=True)(function)
