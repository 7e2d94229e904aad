"""Benchmarks: commands that print figures (`smgdiff bench ...`); tests never assert timings."""
