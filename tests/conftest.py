"""Loads the Hypothesis profile (``tests/profiles.py``) before any test module is imported, and the
shared ``browser`` fixture (``tests/browser.py``)."""

from tests import profiles

profiles.load()

pytest_plugins = ["tests.browser"]
