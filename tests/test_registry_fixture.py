"""The test suite's own registry hygiene (``tests/conftest.py``, ``tests/helpers.py``).

The controller registry is global. These tests check that a test module gets it back as it
found it, and that a module registering a controller when imported is refused, by running
small pytest sessions (pytester, in this process) with the suite's conftest as their plug-in.
"""

from pathlib import Path

import pytest

from wmrctl.controllers import Controller
from wmrctl.registry import (
    controller_names,
    get_controller,
    register_controller,
    unregister_controller,
)

from .helpers import registry_restored, registry_snapshot, same_registry

PLUGIN = Path(__file__).parent / "plugins" / "integrating.py"

# The inner sessions' conftest: this suite's, so that they run its fixture and hooks.
CONFTEST = "pytest_plugins = ['tests.conftest']\n"


def test_registry_restored_undoes_registrations_removals_and_replacements():
    """Whatever is registered, unregistered or replaced inside the block, the registry after it
    holds the very objects it held before, in the same order."""
    before = registry_snapshot()
    with registry_restored():
        first, second = controller_names()[:2]
        spec = get_controller(second)
        unregister_controller(first)
        clone = Controller(name=second, label="x", config=spec.config, law=spec.law)
        with pytest.warns(UserWarning, match="replaces the built-in"):
            register_controller(clone, replace=True)
        register_controller(
            Controller(
                name="only_here",
                label="x",
                config=spec.config,
                law=spec.law,
                section="only_here",
                prefix="oh",
            )  # fmt: skip
        )
        assert not same_registry(registry_snapshot(), before)
    assert same_registry(registry_snapshot(), before)
    assert get_controller(second) is spec


def test_a_module_does_not_see_what_the_module_before_it_registered(pytester):
    """A module that registers a plug-in in a test (and never unregisters it) leaves nothing
    for the next module: the suite's autouse module fixture restores the registry."""
    pytester.makeconftest(CONFTEST)
    pytester.makepyfile(
        test_a=f"""
        from wmrctl.registry import controller_names, load_plugin

        def test_registers():
            load_plugin({str(PLUGIN)!r})
            assert "integrating_test" in controller_names()
        """,
        test_b="""
        from wmrctl.registry import controller_names

        def test_does_not_see_it():
            assert "integrating_test" not in controller_names()
        """,
    )
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider", "test_a.py", "test_b.py")
    result.assert_outcomes(passed=2)
    assert "integrating_test" not in controller_names()


def test_a_module_that_registers_when_imported_is_refused(pytester):
    """Registering at collection time (the module's top level) fails the session with one
    line naming the controller; the registry is put back."""
    before = registry_snapshot()
    pytester.makeconftest(CONFTEST)
    pytester.makepyfile(
        test_at_import=f"""
        from wmrctl.registry import load_plugin

        load_plugin({str(PLUGIN)!r})

        def test_nothing():
            pass
        """
    )
    result = pytester.runpytest_inprocess("-p", "no:cacheprovider")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(
        ["*registry changed while the tests were collected*integrating_test*"]
    )
    assert same_registry(registry_snapshot(), before)
