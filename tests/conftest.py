"""Shared fixtures: the built-in scenario and short, nominal variants of it; a Dask cluster;
the controller registry restored after every test module."""

import logging

import numpy as np
import pytest

from wmrctl.controllers.scenarios import load_scenario
from wmrctl.core.trajectory import make_reference
from wmrctl.scenario import with_overrides

from .helpers import registry_restored, registry_snapshot, restore_registry, same_registry

# pytester: tests/test_registry_fixture.py runs small pytest sessions to check the fixture below.
pytest_plugins = ["pytester"]


@pytest.fixture(scope="session")
def paper():
    """The built-in paper scenario."""
    return load_scenario()


@pytest.fixture(scope="session")
def short(paper):
    """The paper scenario cut to 8 s (the transient and a bit of tracking)."""
    return with_overrides(paper, {"simulation.duration": 8.0})


def on_reference(scenario):
    """``scenario`` with the robot starting exactly on its reference pose at t = 0."""
    r0 = make_reference(scenario.reference, 1.0)(0.0)
    pose = [float(r0.x), float(r0.y), float(r0.theta)]
    return with_overrides(scenario, {"simulation.initial_pose": pose})


def nominal(scenario, **sections):
    """``scenario`` without model uncertainty and disturbance (eq. 5's nominal plant)."""
    overrides = {"plant.uncertainty": 0.0, "disturbance": {"kind": "none"}}
    overrides.update(sections)
    return with_overrides(scenario, overrides)


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of two process workers (one thread each), shut down after the module;
    a skip without Dask."""
    distributed = pytest.importorskip("distributed")
    c = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
        silence_logs=logging.ERROR,
    )  # fmt: skip
    yield c
    c.close()


def max_abs(df, cols):
    return float(np.abs(df[list(cols)].to_numpy()).max())


# The controller registry is global: a controller one test module registers would be seen by
# every module after it (a parametrisation over the registry would change with the order the
# files run in, and with how pytest-xdist shares them out). So nothing registers at collection
# time (checked below), and every module gets the registry back as it found it.
_REGISTRY_AT_START = pytest.StashKey()


# Tests marked ``slow`` (minutes each, e.g. the 1-hour run of
# tests/core/test_hard_trajectories.py) stay out of the quick default run; ``pytest -m slow``
# runs them (CI should run both).
def pytest_configure(config):
    config.addinivalue_line("markers", "slow: takes minutes; skipped unless selected with -m slow")
    config.stash[_REGISTRY_AT_START] = registry_snapshot()


def pytest_collection_finish(session):
    """A test module that registered a controller when imported is an error, named."""
    before = session.config.stash[_REGISTRY_AT_START]
    now = registry_snapshot()
    if not same_registry(now, before):
        changed = {c.name for c in now if all(c is not b for b in before)}
        changed |= {b.name for b in before if all(b is not c for c in now)}
        restore_registry(before)
        raise pytest.UsageError(
            f"the registry changed while the tests were collected ({', '.join(sorted(changed))}): "
            "a test module registers controllers at import; register them in a fixture "
            "(tests/helpers.py: plugin_registered) instead"
        )


@pytest.fixture
def numpy_loop(monkeypatch):
    """The direct engine's NumPy loop even where numba is installed (``WMRCTL_KERNEL=numpy``).

    For a test of a bit-for-bit identity between two runs of which only one has a compiled
    form (wmrctl.compiled): the compiled loop equals the NumPy one to 1e-9, not to the bit
    (tests/engines/test_compiled.py).
    """
    monkeypatch.setenv("WMRCTL_KERNEL", "numpy")


@pytest.fixture(autouse=True, scope="module")
def restored_registry():
    """Every test module: the controller registry as the module found it, restored after its
    last test, whatever its tests and fixtures registered, unregistered or replaced."""
    with registry_restored() as snapshot:
        yield snapshot


def pytest_collection_modifyitems(config, items):
    if "slow" in (config.getoption("markexpr") or ""):
        return
    skip = pytest.mark.skip(reason="slow: run with `pytest -m slow`")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
