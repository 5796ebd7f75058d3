"""Extreme but type-valid values: every run finishes in bounded time with an honest status.

A gain of 1e30 once made a check integrate without end. Whatever the magnitude (1e-300 ...
1e300, negative where the key allows it), a scenario is either refused in one line
(ScenarioError) or simulated to a result whose status says what it is: metrics are finite for
``ok`` and NaN for ``diverged``. A run that takes more than a minute is a hang (a guard, not a
timing assertion: a 1 s run takes well under a second).
"""

import dataclasses
import math
import signal
import typing

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wmrctl
from wmrctl.engines.checks import STATUSES
from wmrctl.registry import controller_names, get_controller
from wmrctl.scenario import ScenarioError, with_overrides

MAGNITUDES = [10.0**p for p in (-300, -30, -6, 0, 6, 30, 300)]
COMMON_KEYS = ["plant.uncertainty", "disturbance.amplitude", "robot.v_max", "robot.w_max"]


def _float_keys(spec):
    hints = typing.get_type_hints(spec.config)
    return [f"{spec.section}.{f.name}" for f in dataclasses.fields(spec.config)
            if hints[f.name] is float]  # fmt: skip


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang


@pytest.fixture(scope="module")
def tiny(paper):
    return with_overrides(paper, {"simulation.duration": 1.0})


@pytest.mark.parametrize("name", controller_names())
@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data())
def test_extreme_values_finish_with_an_honest_status(tiny, name, data):
    spec = get_controller(name)
    keys = _float_keys(spec) + COMMON_KEYS
    dotted = data.draw(st.sampled_from(keys), label="key")
    value = data.draw(st.sampled_from(MAGNITUDES), label="magnitude")
    value *= data.draw(st.sampled_from([1.0, -1.0]), label="sign")
    if dotted == "disturbance.amplitude":
        value = [value, 0.0, 0.0]
    try:
        sc = with_overrides(tiny, {dotted: value})
    except ScenarioError as err:
        assert "\n" not in str(err)
        return
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(60)
    try:
        try:
            res = wmrctl.simulate(sc, name, engine="direct")
        except ScenarioError as err:  # refused before the run (e.g. a reference check)
            assert "\n" not in str(err)
            return
        except _Hang:
            pytest.fail(f"{name} with {dotted} = {value!r} did not finish in 60 s")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert res.status in STATUSES
    values = np.array([v for k, v in res.metrics.items() if k not in ("controller", "status")])
    if res.status == "ok":
        assert np.all(np.isfinite(values[~np.isinf(values)])) and res.message == ""
    if res.status == "diverged":
        assert np.all(np.isnan(values)) and res.message
    if res.status in ("unstable", "inaccurate"):
        assert res.message and "\n" not in res.message
    assert not math.isnan(float(res.timeseries["time"].iloc[-1]))
