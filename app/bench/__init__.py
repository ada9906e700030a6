"""Benchmarks: the ``abbra bench`` commands and what they measure."""
