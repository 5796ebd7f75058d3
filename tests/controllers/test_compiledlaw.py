"""The contract of a compiled form (CompiledLaw): refused in one line when the plug-in is built.

Property: a ``compiled=`` that is not a CompiledLaw, whose ``params`` name something other than
the controller's per-run gains, or that lacks the ``update`` a controller with states needs, is
a PluginError naming the controller and the problem, with or without numba installed (the
check reads the form, it compiles nothing).
"""

from dataclasses import dataclass

import pytest

from wmrctl.controllers import Command, CompiledLaw, Controller, PluginError
from wmrctl.scenario import Section, key


@dataclass(frozen=True)
class _Config(Section):
    """One gain and one structural key."""

    k: float = key(1.0, "1/s", "gain")
    mode: str = key("a", "", "a structural setting")


def _law(step):
    return Command(step.reference.v + 0 * step.e_x, step.reference.w + 0 * step.e_y, {})


def _step(t, dt, x, y, theta, e_x, e_y, e_theta, v_ref, w_ref, z, p, out):
    return v_ref, w_ref


def _update(step, sent):
    return step.state.array


def _build(compiled, **kw):
    return Controller(name="formed", config=_Config, law=_law, compiled=compiled, **kw)


def test_a_well_made_form_is_kept_with_its_params_as_a_tuple():
    spec = _build(CompiledLaw(step=_step, params=["k"]))
    assert spec.compiled.params == ("k",) and spec.compiled.step is _step


@pytest.mark.parametrize(
    "compiled, kw, message",
    [
        (_step, {}, "compiled must be a CompiledLaw"),
        (CompiledLaw(step=_step, params=("kk",)), {}, r"compiled.params \['kk'\] are not per-run"),
        (CompiledLaw(step=_step, params=("mode",)), {}, r"\['mode'\] are not per-run gains"),
        (CompiledLaw(step=_step, params="k"), {}, "must be a tuple of gain names"),
        (CompiledLaw(step=1.0), {}, "compiled.step must be a function"),
        (CompiledLaw(step=_step), {"states": ("a",), "update": _update},
         "compiled.update is required for a controller with states"),
    ],
)  # fmt: skip
def test_a_broken_form_is_one_line_naming_the_controller(compiled, kw, message):
    with pytest.raises(PluginError, match=message) as err:
        _build(compiled, **kw)
    assert str(err.value).startswith("controller 'formed': ") and "\n" not in str(err.value)
