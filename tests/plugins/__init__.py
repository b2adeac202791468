"""pytest plugins of the suite (``-p tests.plugins.NAME``), loaded before cdyn is imported.

Not test modules: each changes what cdyn is for one pytest process (the tests that load
them run that pytest in a subprocess, so nothing leaks into the suite).
"""
