"""Tests of the paper's figures."""
