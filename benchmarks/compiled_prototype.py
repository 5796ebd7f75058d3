"""numba vs JAX for a compiled control step and plant (issue 22): a measured prototype.

One script run measures, side by side on the built-in paper scenario (60 s at dt = 0.01 s):

* the NumPy path of wmrctl for reference: ``wmrctl.simulate(..., engine="direct")`` (checks
  included), its loop alone (:func:`wmrctl.engines.direct.run_loop`) and the NumPy batch engine
  (:func:`wmrctl.engines.batch.run_batch`) on Monte Carlo cases;
* the same loop compiled with numba (``benchmarks/compiled_numba.py``) and with JAX
  (``benchmarks/compiled_jax.py``): steady-state time of one run, time per run-step of a batch of
  ``--runs`` Monte Carlo cases × both controllers, first-call (compile) time with and without an
  on-disk cache, import time of the library, and its install size.

numba and JAX are not dependencies of wmrctl: each lives in its own throwaway virtual
environment (``--numba-python``, ``--jax-python``; default ``.venv-numba`` / ``.venv-jax`` in the
repository, each with ``pip install -e .`` and then ``pip install numba`` or
``pip install jax jaxlib``). The parent (run with the project's own environment) prepares the
inputs from wmrctl's own scenario, reference and FLCs, runs every compiled measurement in a
child process of the other environment, and checks every compiled time series against the
NumPy direct engine before reporting any speed: a fast prototype that is wrong decides nothing.
Every timing is repeated ``--repeat`` times (median and range reported) and the 1-minute load
average is printed with each group, because the machine is shared.

The environments, and the record of what each install added to site-packages::

    for lib in numba jax; do
      python3 -m venv .venv-$lib && . .venv-$lib/bin/activate && pip install -U pip
      pip install -e .
      du -sk "$(python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')" \
          > .install-$lib-before.txt
      if [ $lib = numba ]; then pip install numba; else pip install jax jaxlib; fi
      du -sk "$(python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')" \
          > .install-$lib-after.txt
      deactivate
    done

Usage::

    python benchmarks/compiled_prototype.py [--repeat 5] [--runs 1000] [--numpy-runs 200]
        [--json out.json]

Prints a Markdown report (the section of ``reports/benchmarks.md``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CONTROLLERS = ("fuzzy", "backstepping")
LIBRARIES = ("numba", "jax")
#: Distributions a library adds to an environment that already has wmrctl's dependencies.
ADDED = {"numba": ("numba", "llvmlite"), "jax": ("jax", "jaxlib", "ml_dtypes", "opt_einsum")}
#: Runs of the batch whose first call is timed (the compiled code does not depend on it in numba;
#: JAX compiles for the shape, and its compile time hardly depends on the batch size).
FIRST_CALL_RUNS = 8


def load():
    """The 1-minute load average."""
    return os.getloadavg()[0]


#: CPU seconds (all threads of this process) of the timings of :func:`timed`, by label.
CPU = {}


def timed(fn, repeat, label=None):
    """Call ``fn()`` ``repeat`` times; the list of wall times [s] and the last result.

    With ``label``, the CPU times (process time, every thread) go to ``CPU[label]``: on a loaded
    machine they show what the code costs when the wall time shows what a user waits.
    """
    times, cpu, out = [], [], None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    if label is not None:
        CPU[label] = cpu
    return times, out


# ----------------------------------------------------------------------------------------------
# Inputs, from wmrctl's own functions (parent only)


def make_inputs(n_runs):
    """Every array the compiled loops take, built by wmrctl; and the Monte Carlo cases."""
    import wmrctl
    from wmrctl.analysis.montecarlo import sample_cases
    from wmrctl.controllers.params import scenario_params
    from wmrctl.core.fuzzy import CENTRES
    from wmrctl.core.trajectory import make_reference
    from wmrctl.engines.direct import divergence_bound
    from wmrctl.registry import get_controller

    sc = wmrctl.load_scenario()
    sim, fz, bs, dist = sc.simulation, sc.fuzzy, sc.backstepping, sc.disturbance
    if dist.kind != "sinusoid" or fz.velocity_error != "measured":
        raise SystemExit("error: the prototype covers the sinusoid disturbance, measured mode")
    times = sc.times
    ref = make_reference(sc.reference, sim.duration)(times)
    ref_rows = np.stack([ref.x, ref.y, ref.theta, ref.v, ref.w])
    p = scenario_params(sc, get_controller("fuzzy"))
    flc_v, flc_w = wmrctl.controllers.fuzzy.make_flcs(fz)

    def sinusoid(amplitude, phase):
        a, ph = np.asarray(amplitude, float), np.asarray(phase, float)
        return a * np.cos(ph), a * np.sin(ph)

    a_cos, a_sin = sinusoid(dist.amplitude, dist.phase)
    cases = sample_cases(sc, runs=n_runs)
    b_cos, b_sin = sinusoid(cases["disturbance.amplitude"], cases["disturbance.phase"])
    gamma_v, gamma_w = fz.gamma
    s_ex, s_iex, s_ey, s_eth = fz.input_scale
    signals = {"x_ref": ref.x, "y_ref": ref.y}
    return (
        sc,
        cases,
        {
            "times": times,
            "ref": ref_rows,
            "dt": np.float64(sim.dt),
            "n_sub": np.int64(sim.substeps),
            "q0": np.asarray(sim.initial_pose, float),
            "gain": np.float64(1.0 + sc.plant.uncertainty),
            "a_cos": a_cos,
            "a_sin": a_sin,
            "omega": 2.0 * np.pi * np.asarray(dist.frequency, float),
            "p_fuzzy": np.array(
                [
                    gamma_v,
                    gamma_w,
                    fz.kv,
                    fz.kw,
                    s_ex,
                    s_iex,
                    s_ey,
                    s_eth,
                    fz.integral_limit * s_iex,
                ]
            ),
            "p_backstepping": np.array([bs.kx, bs.ky, bs.ktheta, 0, 0, 0, 0, 0, 0], float),
            "u1": np.asarray(flc_v.U, float),
            "u2": np.asarray(flc_w.U, float),
            "centres": np.asarray(CENTRES, float),
            "qf": -0.5 / np.square(np.broadcast_to(np.asarray(flc_v.sigma, float), CENTRES.shape)),
            "v_max": np.float64(p["limiter_v_max"]),
            "w_max": np.float64(p["limiter_w_max"]),
            "bound_sq": np.float64(divergence_bound(sc, signals) ** 2),
            "batch_q0": np.asarray(cases["simulation.initial_pose"], float),
            "batch_gain": 1.0 + np.asarray(cases["plant.uncertainty"], float),
            "batch_a_cos": b_cos,
            "batch_a_sin": b_sin,
        },
    )


# ----------------------------------------------------------------------------------------------
# Child processes (run with the numba or JAX environment's Python; no wmrctl import)


def _kernel(lib):
    sys.path.insert(0, str(HERE))
    if lib == "numba":
        import compiled_numba as k
    else:
        import compiled_jax as k
    return k


def _calls(lib, k, inp):
    """``one(name)`` and ``batch(name, n)`` closures over the inputs, blocking until done."""
    single = ("times", "ref", "dt", "n_sub", "q0", "gain", "a_cos", "a_sin", "omega")
    tables = ("u1", "u2", "centres", "qf", "v_max", "w_max", "bound_sq")
    ctrl = {"fuzzy": k.FUZZY, "backstepping": k.BACKSTEPPING}
    if lib == "numba":
        # np.load gives 0-d arrays; numba wants the scalars as scalars.
        inp = {key: (v.item() if v.ndim == 0 else v) for key, v in inp.items()}
    else:
        import jax.numpy as jnp

        inp = {key: (v if key == "n_sub" else jnp.asarray(v)) for key, v in inp.items()}
    n_sub = int(inp["n_sub"])

    def args(name, batch=None):
        a = [inp[key] for key in single]
        if batch is not None:
            a[4:8] = [inp["batch_" + key][:batch] for key in ("q0", "gain", "a_cos", "a_sin")]
        a.append(inp["p_" + name])
        a.extend(inp[key] for key in tables)
        return a

    def call(fn, name, batch=None):
        a = args(name, batch)
        if lib == "numba":
            return fn(ctrl[name], a[0], a[1], a[2], n_sub, *a[4:])
        times_, ref_, dt_ = a[0], a[1], a[2]
        out = fn(ctrl[name], n_sub, times_, ref_, dt_, *a[4:])
        return [np.asarray(o) for o in (out if isinstance(out, tuple) else (out,))]

    def one(name):
        out = call(k.run_one, name)
        return np.asarray(out[0]), int(out[1])

    def batch(name, n):
        out = call(k.run_batch, name, n)
        return np.asarray(out[0] if isinstance(out, list) else out)

    return one, batch


def child_first_call(lib, inputs_path):
    """Fresh process: time the import of the kernels and the first calls (compile + run)."""
    t0 = time.perf_counter()
    k = _kernel(lib)
    t_import = time.perf_counter() - t0
    inp = dict(np.load(inputs_path))
    one, batch = _calls(lib, k, inp)
    out = {"import_kernel": t_import}
    for which, call in (("one", one), ("batch", lambda name: batch(name, FIRST_CALL_RUNS))):
        for name in CONTROLLERS:
            c0, t0 = time.process_time(), time.perf_counter()
            call(name)
            out[f"first_{which}_{name}"] = time.perf_counter() - t0
            out[f"cpu_first_{which}_{name}"] = time.process_time() - c0
    return out


def child_steady(lib, inputs_path, repeat, n_runs, out_path):
    """Warm process: steady-state times of one run and of the batch; saves the outputs."""
    k = _kernel(lib)
    inp = dict(np.load(inputs_path))
    one, batch = _calls(lib, k, inp)
    res, saved = {"load": {}}, {}
    for name in CONTROLLERS:
        one(name)  # compile
        batch(name, FIRST_CALL_RUNS)
    for name in CONTROLLERS:
        res["load"][f"one_{name}"] = load()
        t, (series, k_div) = timed(lambda name=name: one(name), repeat, f"one_{name}")
        res[f"one_{name}"], saved[f"one_{name}"] = t, series
        res[f"k_div_{name}"] = k_div
    for name in CONTROLLERS:
        if lib == "jax":
            batch(name, n_runs)  # JAX compiles for this shape (numba's code fits any size)
        res["load"][f"batch_{name}"] = load()
        t, table = timed(lambda name=name: batch(name, n_runs), repeat, f"batch_{name}")
        res[f"batch_{name}"], saved[f"batch_{name}"] = t, table
        res["load"][f"batch_{name}_end"] = load()
    np.savez(out_path, **saved)
    res["cpu"] = CPU
    if lib == "numba":
        import numba

        res["threads"] = numba.config.NUMBA_NUM_THREADS
        res["version"] = numba.__version__
    else:
        import jax

        res["version"] = jax.__version__
        res["devices"] = [str(d) for d in jax.devices()]
    return res


def child_install_size(lib):
    """Bytes of the files of the distributions the library added (importlib.metadata)."""
    from importlib import metadata

    sizes = {}
    for dist_name in ADDED[lib]:
        try:
            dist = metadata.distribution(dist_name)
        except metadata.PackageNotFoundError:
            continue
        total = 0
        for f in dist.files or ():
            path = Path(dist.locate_file(f))
            if path.is_file():
                total += path.stat().st_size
        sizes[f"{dist_name} {dist.version}"] = total
    return sizes


# ----------------------------------------------------------------------------------------------
# Parent


def run_child(python, args, env=None):
    cmd = [str(python), str(Path(__file__).resolve()), *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    if proc.returncode:
        raise SystemExit(f"error: {' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def import_times(python, module, repeat):
    code = f"import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)"
    out = []
    for _ in range(repeat):
        proc = subprocess.run([str(python), "-c", code], capture_output=True, text=True, cwd=ROOT)
        if proc.returncode:
            raise SystemExit(f"error: {python} cannot import {module}: {proc.stderr[-500:]}")
        out.append(float(proc.stdout.strip().splitlines()[-1]))
    return out


def site_du(lib):
    """site-packages size [kB] of the library's venv before and after installing it, if recorded.

    ``.install-<lib>-before.txt`` / ``-after.txt`` hold ``du -sk`` of site-packages around the
    ``pip install`` of the library (written when the environments were made).
    """
    try:
        before, after = (
            int((ROOT / f".install-{lib}-{w}.txt").read_text().split()[0])
            for w in ("before", "after")
        )
    except (OSError, ValueError, IndexError):
        return None
    return before, after


def summary_of(series, times, ref):
    """The batch kernels' summary of a time series: Σ err_x², Σ err_y², final pose."""
    x, y, th = series[0], series[1], series[2]
    return np.array(
        [0.0, np.sum((ref[0] - x) ** 2), np.sum((ref[1] - y) ** 2), x[-1], y[-1], th[-1]]
    )


def med(values):
    return statistics.median(values)


def fmt_t(seconds):
    if seconds < 1e-3:
        return f"{seconds * 1e6:.0f} µs"
    if seconds < 1.0:
        return f"{seconds * 1e3:.1f} ms"
    return f"{seconds:.2f} s"


def rng_t(values):
    return f"{fmt_t(min(values))}–{fmt_t(max(values))}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5, help="repeats of every timing (median)")
    ap.add_argument("--runs", type=int, default=1000, help="Monte Carlo cases of the batch")
    ap.add_argument(
        "--numpy-runs",
        type=int,
        default=200,
        help="cases of the NumPy batch-engine reference (it is slow)",
    )
    ap.add_argument(
        "--check-cases",
        type=int,
        default=3,
        help="batch cases re-run with wmrctl.simulate to check the batch kernels",
    )
    ap.add_argument("--numba-python", default=str(ROOT / ".venv-numba/bin/python"))
    ap.add_argument("--jax-python", default=str(ROOT / ".venv-jax/bin/python"))
    ap.add_argument("--json", help="also write every raw figure to this JSON file")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    for name in ("repeat", "runs", "numpy_runs"):
        if getattr(a, name) < 1:
            ap.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(a, name)}")
    if a.child:
        return child_main(a.child)
    pythons = {"numba": Path(a.numba_python), "jax": Path(a.jax_python)}
    for lib, py in pythons.items():
        if not py.exists():
            raise SystemExit(f"error: --{lib}-python {py} does not exist (see the docstring)")
    return parent_main(a, pythons)


def child_main(args):
    what, lib = args[0], args[1]
    if what == "first":
        out = child_first_call(lib, args[2])
    elif what == "steady":
        out = child_steady(lib, args[2], int(args[3]), int(args[4]), args[5])
    elif what == "size":
        out = child_install_size(lib)
    else:
        raise SystemExit(f"error: unknown child task {what!r}")
    print(json.dumps(out))
    return 0


def parent_main(a, pythons):
    import wmrctl
    from wmrctl.engines.batch import case_scenario, run_batch
    from wmrctl.engines.direct import run_loop

    raw = {"load_start": load(), "uptime": subprocess.getoutput("uptime").strip()}
    sc, cases, inp = make_inputs(a.runs)
    tmp = Path(tempfile.mkdtemp(prefix="wmrctl-compiled-"))
    inputs_path = tmp / "inputs.npz"
    np.savez(inputs_path, **inp)
    n_samples = inp["times"].size
    steps = n_samples - 1

    # --- NumPy reference: the direct engine (checks included), its loop, the batch engine.
    numpy_res = {"load": {}}
    direct = {}
    for name in CONTROLLERS:
        numpy_res["load"][f"simulate_{name}"] = load()
        t, res = timed(
            lambda name=name: wmrctl.simulate(sc, name, engine="direct"),
            a.repeat,
            f"simulate_{name}",
        )
        numpy_res[f"simulate_{name}"] = t
        direct[name] = res.timeseries
        t, _ = timed(lambda name=name: run_loop(sc, name), a.repeat, f"loop_{name}")
        numpy_res[f"loop_{name}"] = t
    np_cases = {key: v[: a.numpy_runs] for key, v in cases.items()}
    for name in CONTROLLERS:
        numpy_res["load"][f"batch_{name}"] = load()
        t, _ = timed(lambda name=name: run_batch(sc, name, np_cases), a.repeat, f"batch_{name}")
        numpy_res[f"batch_{name}"] = t
    numpy_res["import_wmrctl"] = import_times(sys.executable, "wmrctl", a.repeat)
    numpy_res["import_numpy"] = import_times(sys.executable, "numpy", a.repeat)
    numpy_res["cpu"] = dict(CPU)
    raw["numpy"] = numpy_res
    # The batch cases re-run one by one on the direct engine: the reference of the batch kernels.
    check_ref = {
        name: [
            summary_of(
                wmrctl.simulate(case_scenario(sc, cases, i), name, engine="direct")
                .timeseries[["x", "y", "theta"]]
                .to_numpy()
                .T,
                inp["times"],
                inp["ref"],
            )
            for i in range(min(a.check_cases, a.runs))
        ]
        for name in CONTROLLERS
    }

    # --- The compiled prototypes.
    outputs = {}
    for lib, py in pythons.items():
        r = {"load": {}}
        r["size"] = run_child(py, ["--child", "size", lib])
        r["site_du"] = site_du(lib)
        r["import"] = import_times(py, lib, a.repeat)
        r["load"]["first"] = load()
        base_env = dict(os.environ)
        base_env.pop("WMRCTL_PROTO_NUMBA_CACHE", None)
        base_env.pop("WMRCTL_PROTO_JAX_CACHE", None)
        r["first_nocache"] = [
            run_child(py, ["--child", "first", lib, str(inputs_path)], base_env)
            for _ in range(a.repeat)
        ]
        cache_dir = Path(tempfile.mkdtemp(prefix=f"cache-{lib}-", dir=tmp))
        env = dict(base_env)
        if lib == "numba":
            env.update(WMRCTL_PROTO_NUMBA_CACHE="1", NUMBA_CACHE_DIR=str(cache_dir))
        else:
            env.update(WMRCTL_PROTO_JAX_CACHE=str(cache_dir))
        r["first_cache_cold"] = run_child(py, ["--child", "first", lib, str(inputs_path)], env)
        r["first_cache_warm"] = [
            run_child(py, ["--child", "first", lib, str(inputs_path)], env) for _ in range(a.repeat)
        ]
        r["cache_bytes"] = sum(f.stat().st_size for f in cache_dir.rglob("*") if f.is_file())
        out_path = tmp / f"{lib}-out.npz"
        r["steady"] = run_child(
            py,
            ["--child", "steady", lib, str(inputs_path), str(a.repeat), str(a.runs), str(out_path)],
            base_env,
        )
        outputs[lib] = dict(np.load(out_path))
        raw[lib] = r

    # --- Correctness: every compiled series against the NumPy direct engine.
    checks = {}
    for lib in LIBRARIES:
        c = {}
        for name in CONTROLLERS:
            want = direct[name][["x", "y", "theta", "v", "w"]].to_numpy().T
            got = outputs[lib][f"one_{name}"]
            c[f"one_{name}"] = float(np.max(np.abs(got - want)))
            table = outputs[lib][f"batch_{name}"]
            diffs = []
            for i, ref_row in enumerate(check_ref[name]):
                row = table[i].copy()
                # RMS position error over the run (what the sums are for), final pose.
                r_got = np.sqrt(row[1:3] / n_samples)
                r_want = np.sqrt(ref_row[1:3] / n_samples)
                diffs.append(
                    max(np.max(np.abs(r_got - r_want)), np.max(np.abs(row[3:] - ref_row[3:])))
                )
            c[f"batch_{name}"] = float(max(diffs))
            c[f"diverged_{name}"] = int(np.sum(table[:, 0] >= 0))
        checks[lib] = c
    checks["numba_vs_jax_batch"] = {
        name: float(
            np.max(np.abs(outputs["numba"][f"batch_{name}"] - outputs["jax"][f"batch_{name}"]))
        )
        for name in CONTROLLERS
    }
    raw["checks"] = checks
    raw["load_end"] = load()
    raw["uptime_end"] = subprocess.getoutput("uptime").strip()
    raw["args"] = vars(a)
    raw["samples"] = int(n_samples)
    if a.json:
        Path(a.json).write_text(json.dumps(raw, indent=1, default=float))
    print(report(raw, a, steps))
    worst = max(v for lib in LIBRARIES for k, v in checks[lib].items() if not k.startswith("div"))
    if worst > 1e-9:
        print(f"\nerror: a compiled prototype differs from the NumPy engine by {worst:.3g} > 1e-9")
        return 1
    return 0


def report(raw, a, steps):
    n = raw["numpy"]
    lines = []
    add = lines.append
    add(f"Load at the start: `{raw['uptime']}`; at the end: `{raw['uptime_end']}`.")
    add("")
    add("| measurement | NumPy (wmrctl) | numba | JAX | goal |")
    add("| --- | ---: | ---: | ---: | --- |")
    for name in CONTROLLERS:
        row = [f"one 60 s run, {name} (median; range)"]
        row.append(
            f"{fmt_t(med(n[f'simulate_{name}']))} simulate, "
            f"{fmt_t(med(n[f'loop_{name}']))} loop only"
        )
        for lib in LIBRARIES:
            t = raw[lib]["steady"][f"one_{name}"]
            row.append(f"{fmt_t(med(t))} ({rng_t(t)})")
        row.append("≤ 50 ms")
        add("| " + " | ".join(row) + " |")
    for name in CONTROLLERS:
        row = [f"batch, {name}: µs per run-step (median; range)"]
        t = [x / (a.numpy_runs * steps) * 1e6 for x in n[f"batch_{name}"]]
        row.append(f"{med(t):.3g} ({a.numpy_runs} runs, run_batch)")
        for lib in LIBRARIES:
            t = [x / (a.runs * steps) * 1e6 for x in raw[lib]["steady"][f"batch_{name}"]]
            row.append(f"{med(t):.3g} ({min(t):.3g}–{max(t):.3g})")
        row.append("≤ 0.5 µs")
        add("| " + " | ".join(row) + " |")
    # CPU time (every thread of the process): what the code costs whatever the other load.
    for name in CONTROLLERS:
        row = [f"one 60 s run, {name}: CPU time (median)"]
        row.append(
            f"{fmt_t(med(n['cpu'][f'simulate_{name}']))} simulate, "
            f"{fmt_t(med(n['cpu'][f'loop_{name}']))} loop only"
        )
        row.extend(fmt_t(med(raw[lib]["steady"]["cpu"][f"one_{name}"])) for lib in LIBRARIES)
        row.append("")
        add("| " + " | ".join(row) + " |")
    for name in CONTROLLERS:
        row = [f"batch, {name}: CPU µs per run-step, both threads summed (median)"]
        row.append(f"{med(n['cpu'][f'batch_{name}']) / (a.numpy_runs * steps) * 1e6:.3g}")
        for lib in LIBRARIES:
            cpu = raw[lib]["steady"]["cpu"][f"batch_{name}"]
            row.append(f"{med(cpu) / (a.runs * steps) * 1e6:.3g}")
        row.append("")
        add("| " + " | ".join(row) + " |")
    both = []
    for lib in LIBRARIES:
        s = raw[lib]["steady"]
        both.append(
            med([f + b for f, b in zip(s["batch_fuzzy"], s["batch_backstepping"], strict=True)])
        )
    nb = med([f + b for f, b in zip(n["batch_fuzzy"], n["batch_backstepping"], strict=True)])
    add(
        f"| {a.runs} cases × both controllers, wall | {nb * a.runs / a.numpy_runs:.1f} s "
        f"(extrapolated from {a.numpy_runs}) | {both[0]:.2f} s | {both[1]:.2f} s | |"
    )

    def first(lib, key, which, prefix=""):
        v = raw[lib][key]
        v = v if isinstance(v, list) else [v]
        return [sum(x[f"{prefix}first_{which}_{c}"] for c in CONTROLLERS) for x in v]

    for which, label in (
        ("one", "one run of each controller"),
        ("batch", f"a batch ({FIRST_CALL_RUNS} runs) of each"),
    ):
        for key, how in (
            ("first_nocache", "no cache"),
            ("first_cache_cold", "on-disk cache, empty (writes it)"),
            ("first_cache_warm", "on-disk cache, warm"),
        ):
            row = [f"first call, {label}: {how}", "—"]
            for lib in LIBRARIES:
                t = first(lib, key, which)
                cpu = first(lib, key, which, "cpu_")
                row.append(
                    fmt_t(med(t))
                    + (f" ({rng_t(t)})" if len(t) > 1 else "")
                    + f"; CPU {fmt_t(med(cpu))}"
                )
            row.append("compile cost counts in a fresh `compare`")
            add("| " + " | ".join(row) + " |")
    row = ["import of the kernels' module (fresh process, no cache)", "—"]
    for lib in LIBRARIES:
        row.append(fmt_t(med([x["import_kernel"] for x in raw[lib]["first_nocache"]])))
    add("| " + " | ".join(row) + " | |")
    row = [
        "import time of the library (fresh process)",
        f"numpy {fmt_t(med(n['import_numpy']))}, wmrctl {fmt_t(med(n['import_wmrctl']))}",
    ]
    for lib in LIBRARIES:
        row.append(f"{fmt_t(med(raw[lib]['import']))} (`import {lib}`)")
    add("| " + " | ".join(row) + " | |")
    row = ["install size (files of the added distributions)", "—"]
    for lib in LIBRARIES:
        sizes = raw[lib]["size"]
        total = sum(sizes.values()) / 2**20
        row.append(
            f"{total:.0f} MB: " + ", ".join(f"{k} {v / 2**20:.0f}" for k, v in sizes.items())
        )
    add("| " + " | ".join(row) + " | |")
    row = ["site-packages growth (du -sk around `pip install`)", "—"]
    for lib in LIBRARIES:
        du = raw[lib]["site_du"]
        row.append("not recorded" if du is None else f"{(du[1] - du[0]) / 1024:.0f} MB")
    add("| " + " | ".join(row) + " | |")
    row = ["on-disk cache written", "—"]
    for lib in LIBRARIES:
        row.append(f"{raw[lib]['cache_bytes'] / 2**20:.1f} MB")
    add("| " + " | ".join(row) + " | |")
    add("")
    c = raw["checks"]
    add(
        "Agreement with the NumPy direct engine (max |difference|, x, y, θ [m, rad] and v, w "
        "[m/s, rad/s] over the 6,001 samples of one run; for the batch, RMS position error and "
        f"final pose of the first {a.check_cases} cases re-run with `wmrctl.simulate`):"
    )
    for lib in LIBRARIES:
        add(
            f"- {lib}: "
            + ", ".join(
                f"{k.replace('_', ' ')} {v:.2g}"
                for k, v in c[lib].items()
                if not k.startswith("div")
            )
            + "; diverged runs in the batch: "
            + ", ".join(f"{name} {c[lib][f'diverged_{name}']}" for name in CONTROLLERS)
            + "."
        )
    add(
        "- numba vs JAX, every run of the batch (summary rows): "
        + ", ".join(f"{k} {v:.2g}" for k, v in c["numba_vs_jax_batch"].items())
        + "."
    )
    add("")
    s = raw["numba"]["steady"]
    add(
        f"numba {s['version']} ({s['threads']} threads for `prange`), "
        f"JAX {raw['jax']['steady']['version']} ({', '.join(raw['jax']['steady']['devices'])}); "
        f"{a.repeat} repeats of every timing; load during the steady timings: "
        + "; ".join(
            f"{lib} " + ", ".join(f"{k} {v:.1f}" for k, v in raw[lib]["steady"]["load"].items())
            for lib in LIBRARIES
        )
        + "."
    )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
