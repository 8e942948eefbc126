"""A module whose import raises SystemExit (benchmarks/probe_reliability.py)."""

raise SystemExit(0)
