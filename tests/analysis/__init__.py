"""Tests of equilibria, verdicts and work-precision."""
