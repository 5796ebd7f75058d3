"""Signals around worker start-up (``wmrctl.engines.interrupts``).

The end-to-end behaviour (Ctrl-C or SIGTERM at any moment of a parallel study: one line, exit
130 / 143, nothing left) is tested in ``test_execution``; these are the two mechanisms alone.
"""

import os
import signal

import pytest

from wmrctl.engines import interrupts

from ..helpers import python_sigint

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX signals and fork")


def test_a_signal_in_held_reaches_its_handler_at_the_end_of_the_block():
    """SIGTERM raised inside ``held()`` does not run the handler there (the pool or cluster
    being started is not interrupted half-way); it runs once, at the block's end, and the
    handler in place before the block is back."""
    calls = []

    def handler(signum, frame):
        calls.append(signum)

    before = signal.signal(signal.SIGTERM, handler)
    try:
        with interrupts.held():
            signal.raise_signal(signal.SIGTERM)
            signal.raise_signal(signal.SIGTERM)
            inside = list(calls)
        assert inside == []
        assert calls == [signal.SIGTERM]
        assert signal.getsignal(signal.SIGTERM) is handler
    finally:
        signal.signal(signal.SIGTERM, before)


def test_held_blocks_sigint_for_what_starts_in_it_and_restores_the_mask():
    """Inside ``held()`` SIGINT is in the signal mask (a child started there inherits it, so a
    worker cannot be interrupted while it imports); after it, the mask is what it was."""
    before = signal.pthread_sigmask(signal.SIG_BLOCK, set())
    with interrupts.held():
        assert signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, set())
    assert signal.pthread_sigmask(signal.SIG_BLOCK, set()) == before


def _child_state():
    """Fork; the child reports its SIGINT/SIGTERM dispositions and mask through its exit code."""
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        ignored = signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        default = signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
        term_open = signal.SIGTERM not in signal.pthread_sigmask(signal.SIG_BLOCK, set())
        os._exit(ignored * 1 + default * 2 + term_open * 4)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


def test_a_process_forked_in_forks_settled_ignores_sigint_and_dies_by_sigterm():
    """A pool worker forked inside ``forks_settled()`` (under ``held()``'s handlers, as in
    Pool()) starts ignoring SIGINT, with SIGTERM's default action and SIGTERM not blocked: a
    terminate sent the moment after the fork kills it (CPython would drop a signal caught by an
    inherited Python handler before its after-fork clean-up)."""
    with python_sigint():
        with interrupts.forks_settled(), interrupts.held():
            assert _child_state() == 1 + 2 + 4
        # The parent's own dispositions are untouched by its children's settling.
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_forks_outside_forks_settled_are_left_alone():
    """Outside the block a fork keeps the parent's dispositions (Python's default SIGINT
    handler here): the hook settles only the pool's workers, not the user's own forks."""
    with python_sigint():
        code = _child_state()
    assert code & 1 == 0
