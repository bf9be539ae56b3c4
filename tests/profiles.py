"""Hypothesis profiles of the suite: ``repro`` (default) and ``explore`` (``nox -s explore``).

``repro`` is derandomized, with no example database: a run of the suite is a function of the
code, so ``nox -s tests`` and CI pass or fail for the same reason every time. ``explore`` draws
new examples on every run, ten times as many, and prints the blob that reproduces a failure;
a failure found there is pinned in the test as an ``@example``.
"""

import os

from hypothesis import HealthCheck, settings

EXPLORE_FACTOR = 10
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "repro")
if PROFILE not in ("repro", "explore"):
    raise RuntimeError(f"HYPOTHESIS_PROFILE={PROFILE!r}: expected 'repro' or 'explore'")

settings.register_profile("repro", deadline=None, derandomize=True, database=None)
settings.register_profile(
    "explore",
    deadline=None,
    derandomize=False,
    database=None,
    max_examples=100 * EXPLORE_FACTOR,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)


def examples(n: int) -> int:
    """A test's own ``max_examples``: ``n`` under ``repro``, ``EXPLORE_FACTOR * n`` under ``explore``."""
    return n * EXPLORE_FACTOR if PROFILE == "explore" else n


def load() -> None:
    settings.load_profile(PROFILE)
