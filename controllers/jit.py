"""The compiler switch: numba's ``njit`` with the project's options, or the plain function without it.

``TPIK_LAB_NO_NUMBA=1`` (or numba missing) runs every compiled function as the Python it is
written in: the same numbers, slower. ``cache=True`` keeps the machine code between processes.

LLVM's optimisation level is 2 unless ``NUMBA_OPT`` says otherwise. At numba's default, 3, the iCAT
kernel took 34.5 s of CPU to compile against 19.3 s at level 2, for the same time per call (40.6 and
39.4 us) and the same bits (``python -m benchmarks.compile_time``); a fresh checkout's first run
pays the compile once per process. Without fast-math LLVM reorders no floating-point operation at
either level.
"""

from __future__ import annotations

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
