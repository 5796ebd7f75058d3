"""The compiled direct loop (numba) against the NumPy loop it transcribes (wmrctl.compiled).

Property: for every built-in with a compiled form, on every feature the compiled loop covers
(both eq. (9) modes, the velocity filter, Δ, both disturbance kinds, saturating limits, runs of
different parameters at once, divergence by the bound and by a non-finite command), every
recorded signal equals the NumPy loop's to 1e-9, the divergence time is the same, and so are the
NaN samples after it. And: what it does not cover runs on NumPy under "auto" and is refused, in
one line naming why, under "numba". Skipped without numba (the ``fast`` extra).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("numba")

import wmrctl  # noqa: E402
from wmrctl.analysis.montecarlo import sample_cases  # noqa: E402
from wmrctl.compiled import loop as compiled_loop  # noqa: E402
from wmrctl.engines.batch import run_batch  # noqa: E402
from wmrctl.engines.direct import run_loop  # noqa: E402
from wmrctl.scenario import with_overrides  # noqa: E402

TOL = 1e-9


@pytest.fixture(scope="module")
def short():
    """The paper scenario, 12 s (1,201 samples): every feature, a fraction of the time."""
    return with_overrides(wmrctl.load_scenario(), {"simulation.duration": 12.0})


def _same(a, b, tol=TOL):
    assert a.kernel == "numpy" and b.kernel == "numba"
    assert set(a.signals) == set(b.signals)
    np.testing.assert_array_equal(np.isnan(a.diverged_at), np.isnan(b.diverged_at))
    np.testing.assert_allclose(a.diverged_at, b.diverged_at, rtol=0, atol=1e-12)
    for name in a.signals:
        x, y = a.signals[name], b.signals[name]
        np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=name)
        # Where the NumPy loop has a value, the same value (an infinite command included).
        ok = np.isfinite(x)
        np.testing.assert_array_equal(x[~ok & ~np.isnan(x)], y[~ok & ~np.isnan(x)], err_msg=name)
        scale = max(1.0, np.max(np.abs(x[ok]), initial=0.0))
        assert np.max(np.abs(x[ok] - y[ok]), initial=0.0) <= tol * scale, name


def _both(scenario, controller, **kw):
    return (
        run_loop(scenario, controller, kernel="numpy", **kw),
        run_loop(scenario, controller, kernel="numba", **kw),
    )


CASES = {
    "paper": {},
    "no disturbance": {"disturbance.kind": "none"},
    "uncertainty 0.3": {"plant.uncertainty": 0.3},
    "saturating limits": {"robot.v_max": 0.25, "robot.w_max": 0.8},
}


@pytest.mark.parametrize("controller", compiled_loop.LAWS)
@pytest.mark.parametrize("case", sorted(CASES))
def test_every_signal_matches_numpy(short, controller, case):
    sc = with_overrides(short, CASES[case])
    _same(*_both(sc, controller))


@pytest.mark.parametrize(
    "overrides, params",
    [({"fuzzy.velocity_error": "literal"}, None), ({}, {"fuzzy_velocity_filter": 0.1}),
     ({"fuzzy.velocity_error": "literal"}, {"fuzzy_velocity_filter": 0.05}),
     ({}, {"fuzzy_gamma_v": 1.2, "fuzzy_gamma_w": 0.9, "fuzzy_kv": 2.0})],
    ids=["literal eq9", "velocity filter", "literal and filter", "other gains"],
)  # fmt: skip
def test_fuzzy_options_match_numpy(short, overrides, params):
    _same(*_both(with_overrides(short, overrides), "fuzzy", params=params))


@pytest.mark.parametrize(
    "controller, overrides, params",
    [("backstepping_eq9", {"backstepping_eq9.velocity_error": "literal"}, None),
     ("backstepping_eq9", {}, {"bseq9_velocity_filter": 0.1, "bseq9_gamma_v": 1.0}),
     ("fuzzy_no_ff", {}, {"fznoff_kv": 2.0, "fznoff_integral_limit": 0.5}),
     ("linear", {}, {"lin_zeta": 1.2, "lin_g": 30.0})],
    ids=["eq9 ablation literal", "eq9 ablation filter", "no feed-forward", "linear gains"],
)  # fmt: skip
def test_other_builtins_options_match_numpy(short, controller, overrides, params):
    _same(*_both(with_overrides(short, overrides), controller, params=params))


@pytest.mark.parametrize("controller", compiled_loop.LAWS)
def test_runs_with_their_own_parameters_match_numpy(short, controller):
    # Three runs at once: each its own Δ, initial pose and limit, as a batch chunk passes them.
    params = {"plant_uncertainty": np.array([-0.2, 0.0, 0.25]),
              "limiter_v_max": np.array([0.5, 1.0, 2.0])}  # fmt: skip
    poses = np.array([[0.0, 0.0, 0.0], [0.3, -0.2, 0.5], [-0.4, 0.1, -1.0]])
    a, b = _both(short, controller, params=params, initial_pose=poses)
    assert b.signals["x"].shape == (short.times.size, 3)
    _same(a, b)


@pytest.mark.parametrize("controller", compiled_loop.LAWS)
def test_divergence_by_the_bound_matches_numpy(short, controller):
    # A 2 cm bound: the initial error alone exceeds it for some runs, later for others.
    poses = np.array([[0.0, 0.0, 0.0], [0.5, 0.5, 1.0]])
    a, b = _both(short, controller, initial_pose=poses, bound=np.array([0.02, 10.0]))
    assert np.isfinite(b.diverged_at[0])
    _same(a, b)


def test_non_finite_command_diverges_as_numpy(short):
    # An infinite output gain: the first non-zero feedback is an infinite command.
    a, b = _both(short, "backstepping", params={"bs_kx": np.inf})
    assert np.isfinite(b.diverged_at)
    _same(a, b)


def test_record_keeps_only_what_is_asked(short):
    a, b = _both(short, "fuzzy", record=("x", "v_fb", "d_theta"))
    assert set(b.signals) == {"x", "v_fb", "d_theta"}
    _same(a, b)


def test_batch_engine_matches_numpy(short):
    cases = sample_cases(short, runs=6, seed=3)
    out = {}
    for kernel in ("numpy", "numba"):
        out[kernel] = run_batch(short, "fuzzy", cases, record=["x", "w"], kernel=kernel)
    a, b = out["numpy"].frame(), out["numba"].frame()
    assert (a["status"] == b["status"]).all()
    numbers = a.select_dtypes("number").columns
    np.testing.assert_allclose(b[numbers], a[numbers], rtol=TOL, atol=TOL)
    for name in ("x", "w"):
        np.testing.assert_allclose(out["numba"].signals[name], out["numpy"].signals[name],
                                   rtol=0, atol=TOL)  # fmt: skip


def test_simulate_direct_takes_the_compiled_loop_and_matches_interconnect(short):
    direct = wmrctl.simulate(short, "backstepping", engine="direct", checks=False)
    inter = wmrctl.simulate(short, "backstepping", checks=False)
    np.testing.assert_allclose(
        direct.timeseries.to_numpy(), inter.timeseries.to_numpy(), rtol=0, atol=TOL
    )


@pytest.mark.parametrize(
    "change, reason",
    [({"sensor.kind": "noise", "sensor.position_rms": 0.01}, "[sensor]"),
     ({"disturbance.kind": "step"}, "Step"),
     ({"actuator.kind": "first_order"}, "[actuator]")],
    ids=["sensor", "step disturbance", "actuator"],
)  # fmt: skip
def test_what_it_does_not_cover_runs_on_numpy_or_is_refused(short, change, reason):
    sc = with_overrides(short, change)
    assert run_loop(sc, "backstepping").kernel == "numpy"
    with pytest.raises(ValueError, match=f"does not apply.*{reason}".replace("[", r"\[")):
        run_loop(sc, "backstepping", kernel="numba")


def test_other_controllers_and_diagnostics_run_on_numpy(short):
    assert run_loop(short, "lqr").kernel == "numpy"
    with pytest.raises(ValueError, match="'lqr' has no compiled form"):
        run_loop(short, "lqr", kernel="numba")
    with pytest.raises(ValueError, match="own_excess_v"):
        run_loop(short, "fuzzy", kernel="numba", record=("x", "own_excess_v"))


def test_a_plugin_of_a_builtin_name_is_not_taken_for_it(short):
    spec = dataclasses.replace(wmrctl.get_controller("backstepping"), version="plug-in")
    reason = compiled_loop.why_not(spec, source=None, sensor=None, actuator=None, names=())
    assert "has no compiled form" in reason


def test_kernel_names_are_checked(short, monkeypatch):
    with pytest.raises(ValueError, match="unknown kernel 'fast'"):
        run_loop(short, "fuzzy", kernel="fast")
    monkeypatch.setenv(compiled_loop.ENV, "numpy")
    assert run_loop(short, "fuzzy").kernel == "numpy"
    monkeypatch.setenv(compiled_loop.ENV, "jit")
    with pytest.raises(ValueError, match=r"unknown kernel 'jit' in \$WMRCTL_KERNEL"):
        run_loop(short, "fuzzy")


def test_batch_default_is_numpy_and_numba_is_refused_up_front(short):
    # The default keeps a batch's numbers bit for bit whatever is installed.
    a = run_batch(short, "backstepping", n_runs=2, checks=False)
    b = run_batch(short, "backstepping", n_runs=2, checks=False, kernel="numpy")
    assert a.frame().equals(b.frame())
    noisy = with_overrides(short, {"sensor.kind": "noise", "sensor.position_rms": 0.01})
    with pytest.raises(ValueError, match=r"kernel 'numba' does not apply to 'backstepping'"):
        run_batch(noisy, "backstepping", n_runs=2, kernel="numba")
    with pytest.raises(ValueError, match="unknown kernel 'fast'"):
        run_batch(short, "backstepping", n_runs=2, kernel="fast")


def test_batch_auto_follows_the_environment(short, monkeypatch):
    """WMRCTL_KERNEL=numpy: a batch with kernel="auto" is the NumPy batch, bit for bit (its
    chunks cut for NumPy); WMRCTL_KERNEL=numba: "auto" is strict, as in a single run."""
    cases = sample_cases(short, runs=3, seed=1)
    ref = run_batch(short, "backstepping", cases, checks=False, kernel="numpy").frame()
    monkeypatch.setenv(compiled_loop.ENV, "numpy")
    auto = run_batch(short, "backstepping", cases, checks=False, kernel="auto").frame()
    assert auto.equals(ref)
    monkeypatch.setenv(compiled_loop.ENV, "numba")
    with pytest.raises(ValueError, match=r"kernel 'numba' does not apply to 'lqr'"):
        run_batch(short, "lqr", n_runs=2, checks=False, kernel="auto")


def test_command_line_kernel_errors_are_one_line_exit_2(short, tmp_path, monkeypatch, capsys):
    from wmrctl.cli.main import main

    noisy = tmp_path / "noisy.toml"
    noisy.write_text(
        '[simulation]\nduration = 1.0\n[sensor]\nkind = "noise"\nposition_rms = 0.01\n'
    )
    out = tmp_path / "mc"
    code = main(["montecarlo", str(noisy), "--runs", "2", "--out", str(out), "--kernel", "numba"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and not out.exists()
    why = "kernel 'numba' does not apply to 'fuzzy': a [sensor] with pose noise has none"
    assert err == [f"wmrctl: error: {why}"]
    monkeypatch.setenv(compiled_loop.ENV, "bad")
    code = main(["simulate", "--engine", "direct", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "unknown kernel 'bad' in $WMRCTL_KERNEL" in err[0]


def test_sweep_on_the_compiled_loop_matches_numpy(short):
    from wmrctl.analysis.sweep import run_sweep

    grids = ["plant.uncertainty=-0.2:0.2:2", "backstepping.kx=0.5:2:2"]
    a, b = (
        run_sweep(short, grids, controllers="backstepping", kernel=k) for k in ("numpy", "numba")
    )
    numbers = a.points.select_dtypes("number").columns
    assert (a.points["status"] == b.points["status"]).all()
    np.testing.assert_allclose(b.points[numbers], a.points[numbers], rtol=TOL, atol=TOL)
