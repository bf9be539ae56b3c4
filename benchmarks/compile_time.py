"""``python -m benchmarks.compile_time [--levels 3 2 1] [--calls N]``: what numba's LLVM optimisation
level costs the iCAT kernel, to compile (a fresh checkout's first run) and per call.

Each level runs in its own process with its own empty cache directory (``NUMBA_OPT``,
``NUMBA_CACHE_DIR``), the levels one after another in the same command, so that their numbers share
the machine's state; CPU times, since this machine is shared. It also prints whether the kernel's
outputs are bit for bit the same at every level. Prints; asserts nothing about time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

_CHILD = r"""
import json, sys, time
import numpy as np
t0 = time.process_time()
from controllers import icat  # noqa: E402  (numba reads NUMBA_OPT when it is imported)
import numba
rng = np.random.default_rng(0)
n, m = 13, 9
a = rng.uniform(0.2, 1.0, m)
a[4] = 0.0  # a row faded out: the kernel drops it
J = rng.standard_normal((m, n))
x = rng.standard_normal(m)
starts = np.array([0, 3, 6, 9], dtype=np.int64)
args = (a, J, x, starts, n, 1e-4, 1e-3, 1e-2)
t1 = time.process_time()
first = icat._kernel_nb(*args, -1, 0, 0)
with_map = icat._kernel_nb(*args, 1, 0, 3)
t2 = time.process_time()
calls = int(sys.argv[1])
for _ in range(calls):
    icat._kernel_nb(*args, -1, 0, 0)
t3 = time.process_time()
print(json.dumps({
    "opt": int(numba.config.OPT),
    "import_cpu_s": t1 - t0,
    "compile_cpu_s": t2 - t1,
    "call_cpu_us": (t3 - t2) / calls * 1e6,
    "ydot_hex": [float(v).hex() for v in first[0]],
    "K_hex": [float(v).hex() for v in with_map[1].ravel()],
}))
"""


def measure(level: int, calls: int) -> dict:
    """One level in a fresh process with an empty numba cache."""
    with tempfile.TemporaryDirectory(prefix=f"numba-opt{level}-") as cache:
        env = {**os.environ, "NUMBA_OPT": str(level), "NUMBA_CACHE_DIR": cache}
        env.pop("TPIK_LAB_NO_NUMBA", None)
        out = subprocess.run(
            [sys.executable, "-c", _CHILD, str(calls)], env=env, capture_output=True, text=True, check=True
        )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--levels", type=int, nargs="+", default=[3, 2])
    parser.add_argument("--calls", type=int, default=5000)
    args = parser.parse_args(argv)
    rows = [measure(level, args.calls) for level in args.levels]
    reference = rows[0]
    head = ("NUMBA_OPT", "compile [s CPU]", "per call [us CPU]", f"same bits as level {reference['opt']}")
    print(f"{head[0]:>9}  {head[1]:>15}  {head[2]:>17}  {head[3]}")
    for r in rows:
        same = r["ydot_hex"] == reference["ydot_hex"] and r["K_hex"] == reference["K_hex"]
        verdict = "yes" if same else "NO"
        print(f"{r['opt']:>9}  {r['compile_cpu_s']:>15.1f}  {r['call_cpu_us']:>17.1f}  {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
