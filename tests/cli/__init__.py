"""Tests of `cdyn check` and `cdyn equations` through the CLI."""
