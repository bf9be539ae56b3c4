"""The compiler switch: numba's ``njit`` with the project's options, or the plain function without it.

``TPIK_LAB_NO_NUMBA=1`` (or numba missing) runs every compiled function as the Python it is
written in: the same numbers, slower. ``cache=True`` keeps the machine code between processes.
"""

from __future__ import annotations

import os

try:
    if os.environ.get("TPIK_LAB_NO_NUMBA"):
        raise ImportError("TPIK_LAB_NO_NUMBA is set")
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
