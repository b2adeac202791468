"""Tests of one `cdyn run`: results, drift, warm runs, reproducibility, faults, stiff cases."""
