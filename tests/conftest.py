"""Loads the Hypothesis profile (``tests/profiles.py``) before any test module is imported."""

from tests import profiles

profiles.load()
