"""Tests of the symbolic model: the paper's explicit equations."""
