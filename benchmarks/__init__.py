"""Benchmarks of tpik-lab (``nox -s bench``): they print and record timings, and assert nothing about time."""
