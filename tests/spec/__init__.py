"""Tests of the spec layer: YAML reading, expressions, spec sections, bad input, fuzzing."""
