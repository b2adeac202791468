"""Tests of sweeps and batches."""
