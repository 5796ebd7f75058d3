"""A plug-in's compiled form (wmrctl.controllers.CompiledLaw) in the compiled direct loop.

Property: a plug-in that gives ``compiled=CompiledLaw(step, update, params)`` runs through the
same compiled loop as the built-ins, and every recorded signal, its own logged signals and its
state's effect included, equals its NumPy law's run to 1e-9; gains that differ run by run reach
``p`` run by run; a divergence happens at the same sample. A compiled form numba cannot compile
is refused in one line naming the controller (under ``"auto"`` too: never a quiet NumPy run),
and a plug-in without one runs on NumPy, the reason naming how to opt in. Skipped without numba.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("numba")

import wmrctl  # noqa: E402
from wmrctl.analysis.montecarlo import sample_cases  # noqa: E402
from wmrctl.compiled import loop as compiled_loop  # noqa: E402
from wmrctl.controllers import Command, CompiledLaw, Controller  # noqa: E402
from wmrctl.engines.batch import run_batch  # noqa: E402
from wmrctl.engines.direct import run_loop  # noqa: E402
from wmrctl.scenario import Section, key, with_overrides  # noqa: E402

from .test_compiled import TOL, _same  # noqa: E402

EXAMPLE = str(Path(__file__).resolve().parents[2] / "examples" / "my_controller.py")


@pytest.fixture(scope="module")
def short():
    """The paper scenario (sinusoidal d(t), Δ = 0.1), 12 s."""
    return with_overrides(wmrctl.load_scenario(), {"simulation.duration": 12.0})


@pytest.fixture(scope="module")
def samson():
    wmrctl.load_plugin(EXAMPLE)
    return "samson"


@pytest.mark.parametrize("tau", [0.0, 0.05])
def test_example_plugin_compiled_equals_its_numpy_law(short, samson, tau):
    """examples/my_controller.py: a state of three, two logged signals, four gains."""
    sc = with_overrides(short, {"samson.tau": tau})
    a = run_loop(sc, samson, kernel="numpy")
    b = run_loop(sc, samson, kernel="numba")
    assert {"v_law", "w_law"} <= set(a.signals)
    _same(a, b)
    # "auto" takes the compiled form where numba is installed.
    assert run_loop(sc, samson).kernel == "numba"


def test_per_run_gains_reach_p_run_by_run(short, samson):
    """A batch whose runs differ in k2 and tau (and in their cases) equals the NumPy batch's,
    which reads each run's gains: the compiled loop's ``p`` rows are those gains, run by run."""
    cases = sample_cases(short, runs=4, seed=5)
    cases = {**cases, "samson.k2": np.array([2.0, 5.0, 10.0, 40.0]),
             "samson.tau": np.array([0.0, 0.02, 0.05, 0.1])}  # fmt: skip
    out = {k: run_batch(short, samson, cases, record=["x", "w", "v_law"], kernel=k)
           for k in ("numpy", "numba")}  # fmt: skip
    a, b = out["numpy"].frame(), out["numba"].frame()
    assert (a["status"] == b["status"]).all()
    numbers = a.select_dtypes("number").columns
    np.testing.assert_allclose(b[numbers], a[numbers], rtol=TOL, atol=TOL)
    for name in ("x", "w", "v_law"):
        np.testing.assert_allclose(out["numba"].signals[name], out["numpy"].signals[name],
                                   rtol=0, atol=TOL)  # fmt: skip


@dataclass(frozen=True)
class _FlippedConfig(Section):
    """Kanayama's law with the sign of k_x flipped: the along-track error grows."""

    kx: float = key(3.0, "1/s", "along-track gain (applied with the wrong sign)")


def _flipped_law(step):
    r, g = step.reference, step.gains
    return Command(r.v * np.cos(step.e_theta) - g["kx"] * step.e_x, r.w + 0.0 * step.e_y, {})


def _flipped_step(t, dt, x, y, theta, e_x, e_y, e_theta, v_ref, w_ref, z, p, out):
    return v_ref * math.cos(e_theta) - p[0] * e_x, w_ref + 0.0 * e_y


def _other_step(t, dt, x, y, theta, e_x, e_y, e_theta, v_ref, w_ref, z, p, out):
    return v_ref * math.cos(e_theta) + p[0] * e_x, w_ref + 0.0 * e_y  # not _flipped_law's sign


def _late_inf_law(step):
    r = step.reference
    with np.errstate(divide="ignore"):
        boost = np.divide(0.01, np.maximum(0.5 - step.t, 0.0))  # inf from t > 0.5 s on
    return Command(r.v * np.cos(step.e_theta) + boost + 0.0 * step.e_x, r.w + 0.0 * step.e_y, {})


def _late_inf_step(t, dt, x, y, theta, e_x, e_y, e_theta, v_ref, w_ref, z, p, out):
    return v_ref * math.cos(e_theta) + 0.01 / max(0.5 - t, 0.0) + 0.0 * e_x, w_ref + 0.0 * e_y


def _bad_step(t, dt, x, y, theta, e_x, e_y, e_theta, v_ref, w_ref, z, p, out):
    return {"v": 1.0}["v"], object()  # no numba form: dicts of objects


@pytest.fixture
def register():
    names = []

    def add(spec):
        wmrctl.register_controller(spec, replace=True)
        names.append(spec.name)
        return spec.name

    yield add
    for n in names:
        wmrctl.unregister_controller(n)


def test_a_stateless_plugin_diverges_at_the_same_sample(short, register):
    """No state, one gain, no signals; the bound stops both loops at the same sample."""
    name = register(Controller(
        name="flipped", config=_FlippedConfig, law=_flipped_law,
        compiled=CompiledLaw(step=_flipped_step, params=("kx",)),
    ))  # fmt: skip
    sc = with_overrides(short, {"simulation.initial_pose": [0.3, -0.2, 0.1]})
    a = run_loop(sc, name, kernel="numpy", bound=1.0)
    b = run_loop(sc, name, kernel="numba", bound=1.0)
    assert np.isfinite(a.diverged_at).all()  # it does diverge
    _same(a, b)


def _refusals(scenario, register, name, step):
    """The one-line refusals of a plug-in with this compiled ``step``, under "auto" and
    "numba"; its NumPy law still runs (the form is only for the compiled loop)."""
    register(Controller(
        name=name, config=_FlippedConfig, law=_flipped_law,
        compiled=CompiledLaw(step=step, params=("kx",)),
    ))  # fmt: skip
    messages = []
    for kernel in ("auto", "numba"):
        with pytest.raises(compiled_loop.KernelError) as err:
            run_loop(scenario, name, kernel=kernel)
        messages.append(str(err.value))
        assert "\n" not in messages[-1]
    assert run_loop(scenario, name, kernel="numpy").kernel == "numpy"
    return messages


def test_a_late_division_by_zero_is_inf_as_in_the_numpy_law(short, register, capfd):
    """A plug-in that divides by zero half a second in: inf in both loops (numba's
    error_model="numpy"), not an exception numba would print and swallow."""
    name = register(Controller(
        name="late_inf", config=_FlippedConfig, law=_late_inf_law,
        compiled=CompiledLaw(step=_late_inf_step, params=("kx",)),
    ))  # fmt: skip
    a = run_loop(short, name, kernel="numpy")
    b = run_loop(short, name, kernel="numba")
    assert np.isinf(a.signals["v_cmd"]).any()
    _same(a, b)
    assert "Exception ignored" not in capfd.readouterr().err


def test_a_form_numba_cannot_compile_is_one_line_under_auto_too(short, register):
    for message in _refusals(short, register, "bad_form", _bad_step):
        assert message.startswith("controller 'bad_form': its compiled form does not compile")


def test_a_form_that_is_another_law_is_refused_at_first_use(short, register):
    """numba does not check indices or meaning: the first use runs both forms for 100 samples
    and refuses, in one line naming the signal and time, a form that disagrees with its law."""
    for message in _refusals(short, register, "other_form", _other_step):
        assert message.startswith("controller 'other_form': its compiled form disagrees with its")
        # The command is named first: the pose only follows from it.
        assert "v_cmd at t = " in message and "by the law" in message
    with pytest.raises(compiled_loop.KernelError, match="disagrees"):
        run_batch(short, "other_form", n_runs=2, kernel="auto")


def test_a_plugin_without_a_form_runs_on_numpy_and_says_how_to_opt_in(short, register):
    name = register(Controller(name="no_form", config=_FlippedConfig, law=_flipped_law))
    assert run_loop(short, name).kernel == "numpy"
    with pytest.raises(compiled_loop.KernelError, match=r"compiled=CompiledLaw\(\.\.\.\)"):
        run_loop(short, name, kernel="numba")


def test_command_line_refuses_a_bad_form_in_one_line(tmp_path, capsys):
    from wmrctl.cli.main import main

    plugin = tmp_path / "bad_plugin.py"
    plugin.write_text(
        "from dataclasses import dataclass\n"
        "from wmrctl.controllers import Command, CompiledLaw, Controller\n"
        "from wmrctl.scenario import Section, key\n"
        "@dataclass(frozen=True)\n"
        "class C(Section):\n"
        "    k: float = key(1.0, '1/s', 'gain')\n"
        "def law(step):\n"
        "    return Command(step.reference.v + 0 * step.e_x, step.reference.w + 0 * step.e_y, {})\n"
        "def step(t, dt, x, y, theta, e_x, e_y, e_theta, v_ref, w_ref, z, p, out):\n"
        "    return undefined_name, 0.0\n"
        "CONTROLLER = Controller(name='bad_cli', config=C, law=law,\n"
        "                        compiled=CompiledLaw(step=step, params=('k',)))\n"
    )
    scenario = tmp_path / "s.toml"
    scenario.write_text("[simulation]\nduration = 1.0\n")
    out = tmp_path / "sim"
    argv = ["--plugin", str(plugin), "simulate", str(scenario), "--controller", "bad_cli",
            "--engine", "direct", "--out", str(out)]  # fmt: skip
    try:
        code = main(argv)
    finally:
        wmrctl.unregister_controller("bad_cli")
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not out.exists()
    assert len(err) == 1 and "controller 'bad_cli': its compiled form does not compile" in err[0]
