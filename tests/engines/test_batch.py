"""The batch engine: many runs at once through the block functions, each equal to its own
python-control simulation, divergence per run, and the fast forms of the shared physics."""

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest

from wmrctl import simulate, with_overrides
from wmrctl.controllers import Command, Controller, Presentation
from wmrctl.core.disturbance import Sinusoid
from wmrctl.core.metrics import COLUMNS as METRIC_COLUMNS
from wmrctl.core.plant import unicycle_rhs, unicycle_step
from wmrctl.engines.batch import (
    batch_keys,
    case_scenario,
    cases_frame,
    normalise_cases,
    run_batch,
    run_batches,
)
from wmrctl.engines.direct import run_loop
from wmrctl.engines.execution import Execution
from wmrctl.registry import (
    controller_names,
    get_controller,
    register_controller,
    unregister_controller,
)
from wmrctl.scenario import ScenarioError
from wmrctl.scenario.schema import Section, ge, key

# Four runs that differ in everything a batch can vary per run (and a gain each).
CASES = {
    "plant.uncertainty": [0.0, 0.15, -0.25, 0.1],
    "disturbance.amplitude": [
        [0.02, 0.02, 0.05],
        [0.04, 0.0, 0.1],
        [0.0, 0.03, 0.0],
        [0.01, 0.01, 0.2],
    ],
    "disturbance.phase": [[0.0, 1.57, 0.0], [1.0, 2.0, 3.0], [0.5, 0.0, 6.0], [3.0, 3.0, 3.0]],
    "simulation.initial_pose": [
        [0.0, 0.0, 0.0],
        [0.2, -0.1, 0.5],
        [-0.3, 0.2, -0.4],
        [0.1, 0.1, 3.0],
    ],
}
GAINS = {
    "fuzzy": {"fuzzy.kv": [1.0, 1.5, 0.7, 1.2], "fuzzy.gamma": [[0.5, 0.5], [0.2, 0.8]] * 2},
    "backstepping": {"backstepping.ky": [10.0, 5.0, 20.0, 8.0]},
}


@dataclass(frozen=True)
class _IntegralConfig(Section):
    """Test law: Kanayama's law plus a clamped integral of e_x on the speed."""

    kx: float = key(1.0, "1/s", "gain on e_x", ge(0))
    ky: float = key(8.0, "1/m^2", "gain on e_y, times v_r", ge(0))
    ktheta: float = key(3.0, "1/m", "gain on sin e_theta, times v_r", ge(0))
    ki: float = key(0.4, "1/s^2", "gain on the integral of e_x", ge(0))
    limit: float = key(0.5, "m*s", "anti-windup bound of the integral", ge(0))


def _integral_law(step):
    g, r, integral = step.gains, step.reference, step.state["int_e_x"]
    v = r.v * np.cos(step.e_theta) + g["kx"] * step.e_x + g["ki"] * integral
    w = r.w + r.v * (g["ky"] * step.e_y + g["ktheta"] * np.sin(step.e_theta))
    return Command(v, w, {"int_e_x": integral})


def _integral_update(step, sent):
    g = step.gains
    return {"int_e_x": np.clip(step.state["int_e_x"] + step.dt * step.e_x, -g["limit"], g["limit"])}


PLUGIN = "tunemc_engine_plugin"


@pytest.fixture(params=[*controller_names(), PLUGIN])
def any_controller(request):
    """Every controller registered at collection, and one with a state defined here and
    registered through the public path (removed again after the test)."""
    if request.param != PLUGIN:
        yield request.param
        return
    spec = register_controller(
        Controller(
            name=PLUGIN,
            config=_IntegralConfig,
            law=_integral_law,
            update=_integral_update,
            states=("int_e_x",),
            signals=("int_e_x",),
            presentation=Presentation(label="Kanayama + clamped integral of e_x (test)"),
        )
    )
    yield spec.name
    unregister_controller(spec.name)


def gain_cases(controller, factors=(1.0, 0.8, 0.9, 0.7)):
    """Per-run gains of ``controller``: the hand-picked ones of :data:`GAINS`, else every finite
    gain of its defaults times ``factors`` (one per run; below 1, so that upper bounds hold)."""
    spec = get_controller(controller)
    if spec.name in GAINS:
        return GAINS[spec.name]
    config = spec.config()
    cases = {}
    for f in dataclasses.fields(config):
        dotted = f"{spec.section}.{f.name}"
        value = getattr(config, f.name)
        if dotted in spec.batch_keys and value is not None and np.all(np.isfinite(value)):
            cases[dotted] = [np.multiply(value, k).tolist() for k in factors]
    return cases


@pytest.fixture(scope="module")
def short(paper):
    return with_overrides(paper, {"simulation.duration": 3.0})


def textbook_rk4(t, q, u, dt, delta, disturbance, substeps):
    """Stage-by-stage classical RK4 of eq. (1) with the command held (the reference form)."""
    h = dt / substeps
    for i in range(substeps):
        t0 = t + i * h
        d0, dm, d1 = (disturbance(t0 + c * h) if disturbance else 0.0 for c in (0.0, 0.5, 1.0))
        k1 = unicycle_rhs(q, u, delta, d0)
        k2 = unicycle_rhs(q + h / 2 * k1, u, delta, dm)
        k3 = unicycle_rhs(q + h / 2 * k2, u, delta, dm)
        k4 = unicycle_rhs(q + h * k3, u, delta, d1)
        q = q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return q


@pytest.mark.parametrize("substeps", [1, 3, 4])
@pytest.mark.parametrize("dt", [0.01, 0.3])
@pytest.mark.parametrize("disturbed", [False, True])
def test_closed_form_rk4_is_textbook_rk4(substeps, dt, disturbed):
    """The vectorised RK4 step (all stage headings from one linear map) equals stage-by-stage
    RK4 of eq. (1) to rounding, for a batch of runs and for each run alone."""
    rng = np.random.default_rng(substeps)
    q = rng.normal(size=(7, 3)) * 3
    u = rng.normal(size=(7, 2)) * 2
    delta = rng.uniform(-0.5, 0.5, 7)
    amp, freq, phase = (
        rng.normal(size=(7, 3)) * 0.3,
        rng.uniform(0, 2, (7, 3)),
        rng.normal(size=(7, 3)),
    )
    d = Sinusoid(amp, freq, phase) if disturbed else None
    batch = unicycle_step(1.3, q, u, dt, delta, d, substeps)
    np.testing.assert_allclose(
        batch, textbook_rk4(1.3, q, u, dt, delta, d, substeps), rtol=0, atol=1e-14
    )
    for i in range(7):
        di = Sinusoid(amp[i], freq[i], phase[i]) if disturbed else None
        one = unicycle_step(1.3, q[i], u[i], dt, delta[i], di, substeps)
        np.testing.assert_allclose(one, batch[i], rtol=0, atol=1e-14)


@pytest.mark.parametrize(
    "shapes",
    [((3,), (3,), (3,)), ((5, 3), (3,), (5, 3)), ((3,), (5, 3), (3,)), ((2, 5, 3), (3,), (5, 3))],
)
def test_sinusoid_broadcasts_runs_and_times(shapes):
    """d_i = a_i·sin(2π f_i t + φ_i) for any run axes of a, f, φ and any time axes of t: the
    result has shape t.shape + run axes + (3,) (the contract the plant and the engine rely on)."""
    rng = np.random.default_rng(0)
    a, f, p = (rng.normal(size=s) for s in shapes)
    d = Sinusoid(a, np.abs(f), p)
    for t in (0.3, np.linspace(0.0, 3.0, 9), np.ones((2, 4))):
        t = np.asarray(t)
        axes = t.shape + (1,) * max(a.ndim, f.ndim, p.ndim)
        want = a * np.sin(2 * np.pi * np.abs(f) * t.reshape(axes) + p)
        got = d(t)
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)


def test_every_batch_run_equals_its_interconnected_simulation(short, any_controller):
    """Run i of a batch equals ``control.input_output_response`` of the Fig. 3 interconnection
    for the scenario of run i (different Δ, disturbance, initial pose and gains), for every
    registered controller and a plug-in: every logged signal to 1e-9, the same status, and the
    same metrics to a relative 1e-9."""
    controller = any_controller
    cases = {**CASES, **gain_cases(controller)}
    batch = run_batch(short, controller, cases, record="all")
    assert list(batch.status) == ["ok"] * 4
    for i in range(4):
        ref = simulate(case_scenario(short, cases, i), controller, engine="interconnect")
        assert ref.status == "ok"
        for name, values in batch.signals.items():
            np.testing.assert_allclose(
                values[:, i], ref.timeseries[name].to_numpy(), rtol=0, atol=1e-9, err_msg=name
            )
        for m in METRIC_COLUMNS:
            np.testing.assert_allclose(batch.metrics.loc[i, m], ref.metrics[m], rtol=1e-9)


@pytest.mark.parametrize(
    ("controller", "key", "bad"),
    # [fuzzy] kv < 0 (positive feedback) is refused at load now: a plant too fast instead.
    [("fuzzy", "plant.uncertainty", 300.0), ("backstepping", "plant.uncertainty", 300.0)],
)
def test_a_diverging_run_is_marked_and_spoils_no_other(short, controller, key, bad):
    """One run of a batch is made unstable (a plant 301 times faster than modelled): it alone
    is ``diverged`` with NaN metrics and NaN samples from its divergence on, and the other runs
    equal both a batch without it and their own interconnected simulations."""
    good = {"fuzzy.kv": 1.0, "plant.uncertainty": 0.1}[key]
    cases = {key: [good, bad, 0.5 * good]}
    batch = run_batch(short, controller, cases, record="all")
    assert list(batch.status) == ["ok", "diverged", "ok"]
    assert np.isnan(batch.diverged_at[[0, 2]]).all() and 0 < batch.diverged_at[1] < 3.0
    assert batch.metrics.loc[1, list(METRIC_COLUMNS)].isna().all()
    after = batch.time >= batch.diverged_at[1]
    assert np.isnan(batch.signals["x"][after, 1]).all()
    assert np.isfinite(batch.signals["x"][~after, 1]).all()
    assert simulate(case_scenario(short, cases, 1), controller).status == "diverged"
    alone = run_batch(short, controller, {key: [good, 0.5 * good]}, record="all")
    for j, i in ((0, 0), (1, 2)):
        ref = simulate(case_scenario(short, cases, i), controller, engine="interconnect")
        for name in ("x", "y", "theta", "v", "w"):
            np.testing.assert_allclose(
                batch.signals[name][:, i], alone.signals[name][:, j], rtol=0, atol=1e-12
            )
            np.testing.assert_allclose(
                batch.signals[name][:, i], ref.timeseries[name], rtol=0, atol=1e-9
            )


def test_a_non_finite_run_is_frozen_and_the_batch_goes_on(short):
    """Without a position bound the loop runs a diverging run to inf: the engine marks it when
    its state stops being finite, blanks it from then on, and the other runs are the same as
    when they run alone."""
    delta = np.array([0.1, 300.0, -0.2])
    loop = run_loop(short, "fuzzy", params={"plant_uncertainty": delta})
    assert np.isnan(loop.diverged_at[[0, 2]]).all() and np.isfinite(loop.diverged_at[1])
    after = loop.time >= loop.diverged_at[1]
    assert np.isnan(loop.signals["x"][after, 1]).all() and after.any()
    for i in (0, 2):
        alone = run_loop(short, "fuzzy", params={"plant_uncertainty": delta[i]})
        np.testing.assert_allclose(loop.signals["x"][:, i], alone.signals["x"], atol=1e-12)


def test_chunks_and_workers_do_not_change_the_results(short):
    """Splitting the runs into chunks and the chunks over two processes gives the same
    per-run results as one in-process batch (the same seed gives the same study)."""
    cases = normalise_cases(CASES)[0]
    one = run_batches(short, ["fuzzy", "backstepping"], cases, execution=Execution(workers=1))
    split = run_batches(
        short, ["fuzzy", "backstepping"], cases, execution=Execution(chunk_size=3, workers=2)
    )
    for c in one:
        assert (one[c].status == split[c].status).all()
        np.testing.assert_allclose(
            one[c].metrics[list(METRIC_COLUMNS)].to_numpy(),
            split[c].metrics[list(METRIC_COLUMNS)].to_numpy(),
            rtol=1e-12,
        )


def test_progress_counts_every_run_sample(short):
    """The progress callback adds up to controllers × runs × samples."""
    seen = []
    run_batches(short, ["backstepping"], CASES, execution=Execution(progress=seen.append))
    assert sum(seen) == 4 * short.n_samples


def test_identical_runs_without_cases(short):
    """``n_runs`` copies of the scenario itself: every run equals a plain simulation."""
    batch = run_batch(short, "backstepping", n_runs=3)
    ref = simulate(short, "backstepping", engine="direct").metrics
    for i in range(3):
        assert batch.metrics.loc[i, "rmse_err_x"] == pytest.approx(ref["rmse_err_x"], rel=1e-12)


def test_cases_table_names_every_element():
    """Array-valued keys become one column per element, named by channel."""
    frame = cases_frame(CASES)
    assert list(frame.columns[:4]) == [
        "plant.uncertainty",
        "disturbance.amplitude[x]",
        "disturbance.amplitude[y]",
        "disturbance.amplitude[theta]",
    ]
    assert frame.shape == (4, 10)
    assert frame.loc[3, "simulation.initial_pose[theta]"] == 3.0


def test_bad_cases_are_one_line_errors_naming_the_key(short, paper):
    """A key that cannot vary per run, arrays of different lengths, a value outside its domain
    (naming the run), an unknown signal and a non-kinematic plant are refused, in one line."""
    with pytest.raises(ScenarioError, match=r"simulation.dt: cannot vary per run"):
        run_batch(short, "fuzzy", {"simulation.dt": [0.01, 0.02]})
    with pytest.raises(ScenarioError, match="one value per run"):
        run_batch(short, "fuzzy", {"fuzzy.kv": [1.0, 2.0], "fuzzy.kw": [1.0]})
    with pytest.raises(ScenarioError, match=r"run 1: \[plant\] uncertainty: must be > -1") as err:
        run_batch(short, "fuzzy", {"plant.uncertainty": [0.0, -2.0]})
    assert "\n" not in str(err.value)
    with pytest.raises(ScenarioError, match="not a key of kind 'none'"):
        run_batch(
            with_overrides(short, {"disturbance": {"kind": "none"}}),
            "fuzzy",
            {"disturbance.phase": [[0.0, 0.0, 0.0]]},
        )
    with pytest.raises(ValueError, match="unknown signal"):
        run_batch(short, "backstepping", n_runs=1, record=["v_ff"])
    with pytest.raises(ScenarioError, match=r"\[plant\] model: the batch engine"):
        run_batch(with_overrides(short, {"plant.model": "mujoco"}), "fuzzy", n_runs=1)
    assert "simulation.initial_pose" in batch_keys()


def test_the_batch_engine_imports_no_python_control():
    """The batch engine sits below the python-control layer: importing it (bypassing the
    package's own __init__, which may load other layers) and resolving the registry's built-ins
    does not import python-control, so Monte Carlo and tuning workers stay light."""
    import subprocess
    import sys
    from pathlib import Path

    import wmrctl

    code = (
        "import sys, types\n"
        "pkg = types.ModuleType('wmrctl')\n"
        f"pkg.__path__ = [{str(Path(wmrctl.__file__).parent)!r}]\n"
        "sys.modules['wmrctl'] = pkg\n"
        "import wmrctl.engines.batch as b\n"
        "assert 'fuzzy.kv' in b.batch_keys()\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'control'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_allocator_is_tuned_only_when_asked(short, monkeypatch):
    """glibc's mallopt is process-wide: an in-process batch leaves the caller's allocator alone
    unless ``Execution(tune_memory=True)`` (then once), and the results do not depend on it."""
    from wmrctl.engines import batch as B

    calls = []
    monkeypatch.setattr(B, "prefer_heap_memory", lambda: calls.append(1))
    plain = run_batch(short, "backstepping", CASES, execution=Execution(workers=1))
    assert calls == []
    tuned = run_batch(
        short, "backstepping", CASES, execution=Execution(workers=1, tune_memory=True)
    )
    assert calls == [1]
    # Same path, same inputs (only the allocator differs): must be bit-exact.
    np.testing.assert_array_equal(
        plain.metrics[list(METRIC_COLUMNS)].to_numpy(), tuned.metrics[list(METRIC_COLUMNS)]
    )


def test_controller_names_are_checked_at_call_time(short):
    """An unknown name is a one-line UnknownControllerError naming the registered ones, and a
    controller listed twice is refused (its results would be merged into one table)."""
    from wmrctl.registry import UnknownControllerError

    with pytest.raises(UnknownControllerError, match="registered: fuzzy, backstepping") as err:
        run_batches(short, ["fuzzy", "pid"], n_runs=1)
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="listed twice"):
        run_batches(short, ["fuzzy", "fuzzy"], n_runs=1)
