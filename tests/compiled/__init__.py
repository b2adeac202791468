"""Tests of the compiled backend against the Python backend and closed forms."""
