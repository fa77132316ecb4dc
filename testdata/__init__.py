"""Generators of test data (synthetic run folders, synthetic microscope videos, fake runners and engines),
shared by the tests and the benchmarks.
"""
