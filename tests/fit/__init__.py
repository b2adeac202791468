"""Tests of `cdyn fit`: estimates, uncertainties, identifiability, data checks."""
