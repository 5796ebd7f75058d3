"""Helpers shared by several test modules (assertions, child-process set-up, the registry)."""

import contextlib
import signal


def one_line_error(capsys, *needles):
    """The captured stderr: one line, no traceback, containing every needle; returned."""
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, err
    return err


def default_sigint():
    """In the child before exec: Ctrl-C's default action. A test runner started in the
    background of a non-interactive shell ignores SIGINT, its children inherit that, and Python
    then installs no KeyboardInterrupt handler: the signal would be lost, not tested."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextlib.contextmanager
def python_sigint():
    """Python's own Ctrl-C handler for the block, as in an interactive session, whatever this
    process inherited: run in the background of a non-interactive shell (``nohup ... &``), the
    test runner starts with SIGINT ignored, and Python then installs no handler."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


def assert_metrics_close(actual, expected, rel, what=""):
    """Two metric dicts (``result.metrics``): the same keys, the text and integer entries equal,
    the float entries within ``rel`` (relative; NaN equals NaN, inf equals inf of its sign).
    For two code paths that should agree to rounding, not bit for bit."""
    import pytest

    assert actual.keys() == expected.keys(), what
    floats = {k for k, v in expected.items() if isinstance(v, float)}
    assert {k: actual[k] for k in expected.keys() - floats} == {
        k: expected[k] for k in expected.keys() - floats
    }, what
    got = {k: actual[k] for k in floats}
    assert got == pytest.approx({k: expected[k] for k in floats}, rel=rel, nan_ok=True), what


@contextlib.contextmanager
def plugin_registered(path):
    """The controllers of the plug-in file ``path``, registered inside the block only: whatever
    it registered is unregistered on the way out, so that no other test module sees it."""
    from wmrctl.registry import controller_names, load_plugin, unregister_controller

    before = set(controller_names())
    module = load_plugin(path)
    try:
        yield module
    finally:
        for name in set(controller_names()) - before:
            unregister_controller(name)


def registry_snapshot():
    """The registered controllers, in order (the objects themselves): what
    :func:`registry_restored` puts back. Loads the built-ins first if nothing has yet."""
    from wmrctl.registry import controllers

    return controllers()


def same_registry(a, b):
    """Two snapshots hold the same controller objects (identity, not equality) in the same order."""
    return len(a) == len(b) and all(x is y for x, y in zip(a, b, strict=True))


def restore_registry(snapshot):
    """Put the registry back to ``snapshot`` (from :func:`registry_snapshot`): the same
    controller objects in the same order, whatever was registered, unregistered or replaced
    since. Through the public API only, so that it holds whatever the registry keeps inside."""
    from wmrctl.registry import controller_names, register_controller, unregister_controller

    if same_registry(registry_snapshot(), snapshot):
        return
    # All out, then back in order: the order is that of tables and figures, and re-registering
    # in order cannot collide (the snapshot was a valid registry).
    for name in controller_names():
        unregister_controller(name)
    for spec in snapshot:
        register_controller(spec)


@contextlib.contextmanager
def registry_restored():
    """The registry as it was on entry, restored on the way out (``tests/conftest.py`` wraps
    every test module in this)."""
    snapshot = registry_snapshot()
    try:
        yield snapshot
    finally:
        restore_registry(snapshot)
