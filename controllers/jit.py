"""The compiler switch: numba's ``njit`` with the project's options, or the plain function without it.

``TPIK_LAB_NO_NUMBA=1`` (or numba missing) runs every compiled function as the Python it is
written in: the same numbers, slower. ``cache=True`` keeps the machine code between processes.

LLVM's optimisation level is 2 unless ``NUMBA_OPT`` says otherwise. At numba's default, 3, the iCAT
kernel took 34.5 s of CPU to compile against 19.3 s at level 2, for the same time per call and the same
bits. Most of that was LLVM optimising numba's code for array expressions, slice assignment (its
error message's string formatting) and fancy indexing; written out as loops (stop 28), the kernel
compiles in 11-13 s at either level, 35-37 us per call, the same bits (``python -m
benchmarks.compile_time --levels 2 3 2 3``, machine loaded). Level 2 stays (the two levels no longer
differ at the kernel). A fresh checkout's first run pays the compile once per process; ``cache=True``
keeps it on disk for every later process. Without fast-math LLVM reorders no floating-point operation
at either level.
"""

from __future__ import annotations

import functools
import os

try:
    if os.environ.get("TPIK_LAB_NO_NUMBA"):
        raise ImportError("TPIK_LAB_NO_NUMBA is set")
    os.environ.setdefault("NUMBA_OPT", "2")  # read when numba is imported: see the docstring
    import numba
except ImportError:  # plain Python and numpy: same numbers, slower
    numba = None

COMPILED = numba is not None
"""Whether :func:`jit` compiles (numba is installed and ``TPIK_LAB_NO_NUMBA`` is not set)."""


def jit(fn):
    """``fn`` compiled by numba (cached on disk, numpy's error model, no GIL), or ``fn`` itself."""
    if numba is None:
        return fn
    return numba.njit(cache=True, error_model="numpy", nogil=True)(fn)


ANY_1D = numba.types.Array(numba.types.float64, 1, "A", readonly=True) if numba else None
"""A float vector of any layout, writable or not, as a compiled function reads it (with :func:`jit_once`)."""
ANY_2D = numba.types.Array(numba.types.float64, 2, "A", readonly=True) if numba else None
"""A float matrix of any layout (Drake's column-major poses, read-only constants), read-only."""
FLOAT = numba.types.float64 if numba else None
"""A float scalar."""
VECTOR = numba.types.float64[::1] if numba else None
"""A new float vector, as a compiled function returns it."""


def signature(result, *args):
    """numba's signature ``result(*args)`` (None without numba); a tuple ``result`` returns several."""
    if numba is None:
        return None
    if isinstance(result, tuple):
        result = numba.types.Tuple(result)
    return result(*args)


def jit_once(sig):
    """:func:`jit` with one explicit signature: compiled (or loaded from the cache) at the first call,
    which then takes arguments of any layout, read-only or not, without compiling again.

    A plainly jitted function compiles once per combination of its arguments' layouts and writability
    (Drake's poses are column-major, shared constants read-only), ~1-3 s each on a fresh checkout;
    with :data:`ANY_1D` / :data:`ANY_2D` in ``sig`` one compilation serves them all. Compiled on first
    use, not at import: every run imports every mission's modules. For Python callers (a compiled
    caller takes the plain function ``.dispatcher``); ~0.2 us per call on top of numba's dispatch.
    """
    if numba is None:
        return lambda fn: fn

    def wrap(fn):
        dispatcher = numba.njit(cache=True, error_model="numpy", nogil=True)(fn)

        def first_call(*args):
            nonlocal call
            dispatcher.compile(sig)
            dispatcher.disable_compile()  # other argument types convert to sig's, or raise TypeError
            call = dispatcher
            return dispatcher(*args)

        call = first_call

        @functools.wraps(fn)
        def entry(*args):
            return call(*args)

        entry.dispatcher = dispatcher
        return entry

    return wrap
