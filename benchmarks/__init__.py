"""Benchmarks of the MDP engine against its peers; run ``python -m benchmarks.run --help``."""
