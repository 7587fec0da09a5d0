"""Benchmarks of the kit: ``python -m uanb.bench NAME`` (``calibration``, ...).

Each benchmark prints what it measured, how (sizes, threads, repeats) and the ratio to a
baseline run in the same process, so numbers from a shared, noisy machine stay comparable.
"""
