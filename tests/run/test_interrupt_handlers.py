"""Signal handlers of cdyn.engine.interrupts put back after a signal that lands while
they are being installed.

``deferred()`` (which holds SIGINT/SIGTERM while a segment is added to a result) installs
one handler per signal. A SIGTERM arriving after SIGINT's deferring handler went in but
before SIGTERM's ran the handler in force, ``raising()``'s, which raises Interrupted out
of the installation: the block was never entered, so nothing restored SIGINT, and every
Ctrl-C was then swallowed by a handler that only records it, until the outer block ended
(through the result's write). The installation now puts back what it replaced.
"""

from __future__ import annotations

import signal

import pytest

from cdyn.engine import interrupts


def test_a_signal_during_the_installation_restores_the_handlers_replaced(monkeypatch):
    real_signal = signal.signal
    installs = []

    def signal_then_sigterm(sig, handler):
        previous = real_signal(sig, handler)
        installs.append(sig)
        if len(installs) == 1:  # between the two installs of deferred()
            signal.raise_signal(signal.SIGTERM)
        return previous

    with interrupts.raising():
        outer = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
        monkeypatch.setattr(interrupts.signal, "signal", signal_then_sigterm)
        with pytest.raises(interrupts.Interrupted):
            with interrupts.deferred():
                pytest.fail("the block ran although the installation was interrupted")
        monkeypatch.setattr(interrupts.signal, "signal", real_signal)
        assert installs[0] == signal.SIGINT
        # raising()'s handlers are back: a Ctrl-C now raises instead of being recorded
        assert {s: signal.getsignal(s) for s in outer} == outer
    interrupts.clear_pending()
