"""Benchmarks (``rehabctl bench``) and the independent numpy reference of eq. (12)."""
