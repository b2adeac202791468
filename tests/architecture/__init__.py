"""Tests of the layering of the code (import rules)."""
