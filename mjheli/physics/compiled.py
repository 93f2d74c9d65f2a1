"""How mjheli compiles its physics: numba's `njit`, cached in a user-writable directory.

Every kernel of the physics (rotor, rigid body, integrators, controller, flights) is a plain
scalar function decorated with `kernel`; the Python API calls the very same functions, so there
is one source of each equation. With ``NUMBA_DISABLE_JIT=1`` they run as ordinary Python (the
tests run the agreement checks both ways).

Compiled code is cached on disk once per machine, in ``$MJHELI_CACHE_DIR`` or else
``$XDG_CACHE_HOME/mjheli`` (``~/.cache/mjheli``), never inside site-packages, in a folder named
by a digest of mjheli's own sources: numba checks only the file of each cached function, not the
files of the kernels it calls, so any change to mjheli starts a fresh cache. Status codes let
kernels report failures without raising, which native code (the MuJoCo callback) cannot do.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path


def cache_dir() -> Path:
    """Where compiled kernels are cached."""
    explicit = os.environ.get("MJHELI_CACHE_DIR")
    if explicit:
        return Path(explicit)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "mjheli"


def _sources_digest() -> str:
    """16 hex digits of a digest of mjheli's Python sources, every layer's."""
    package = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for source in sorted(package.rglob("*.py")):
        digest.update(source.relative_to(package).as_posix().encode())
        digest.update(source.read_bytes())
    return digest.hexdigest()[:16]


# numba reads its cache directory when it is imported: set it first (a user's own setting wins).
_USER_CACHE = "NUMBA_CACHE_DIR" in os.environ
os.environ.setdefault("NUMBA_CACHE_DIR", str(cache_dir() / "numba" / _sources_digest()))

import numba  # noqa: E402

if not _USER_CACHE:  # numba may have been imported before mjheli, with its own default
    numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
KERNEL_CACHE = Path(numba.config.CACHE_DIR)


def cache_is_cold(cache: Path = KERNEL_CACHE, kernel=None) -> bool:
    """True until the kernels, or the one `kernel`, have been compiled into the cache once (the first run is slow)."""
    function = getattr(kernel, "py_func", None)  # numba's index of a kernel: MODULE.FUNCTION-LINE.pyXY.nbi
    pattern = "*.nbi" if function is None else f"{function.__module__.rpartition('.')[2]}.{function.__qualname__}-*.nbi"
    return not cache.is_dir() or not any(cache.rglob(pattern))


def compile_notice(cache: Path = KERNEL_CACHE, kernel=None) -> str | None:
    """What a command says before its first flight: that the kernels (or the one `kernel` it flies
    on) compile once, or that they compile on every run because `cache` cannot be written (numba
    then caches nothing, silently); None when they are cached."""
    try:
        cache.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=cache).close()
    except OSError as error:
        return (f"mjheli: the kernel cache {cache} cannot be written ({error.strerror or error}), so the physics kernels "
                "compile again on every run (about 40 s on a 2-core machine); set MJHELI_CACHE_DIR to a writable folder")
    if not cache_is_cold(cache, kernel):
        return None
    return f"mjheli: compiling the physics kernels, once for this machine (about 40 s on a 2-core machine; cached in {cache})"

JIT_DISABLED = bool(numba.config.DISABLE_JIT)

# Status codes of the kernels (0: fine).
OK = 0
ROTOR_DID_NOT_CONVERGE = 1  # thrust/inflow solve failed: an impossible stage state
NOT_FINITE = 2  # the state left the finite numbers
EULER_SINGULAR = 3  # the reference model's Euler angles are too close to theta = +-pi/2
GROUNDED = 4  # a skid of the reference model reached the ground (it models no contact)


def kernel(function):
    """A physics kernel: nopython, cached, IEEE arithmetic (x / 0 is inf or nan, never an exception)."""
    return numba.njit(cache=True, error_model="numpy")(function)


def inline_kernel(function):
    """A small kernel that its callers compile into themselves (numba inlines it; LLVM does not
    inline across numba's functions by itself): a third off a reference-model step."""
    return numba.njit(cache=True, error_model="numpy", inline="always")(function)


def parallel_kernel(function):
    """A kernel whose `numba.prange` loops run on all cores."""
    return numba.njit(cache=True, error_model="numpy", parallel=True)(function)
