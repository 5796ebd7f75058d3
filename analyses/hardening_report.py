"""What wmrctl answers to hostile inputs and hard cases, measured: writes reports/hardening.md.

Every number and message in the report comes from running the code:

1. each hostile scenario of ``tests/cli/test_hardening.py`` through the command line: exit code and
   the one stderr line it prints;
2. a dt sweep of the paper's scenario: status, worst spectral radius of the linearised sampled
   loop, plant integration error per sample, steady-state errors (numerical honesty);
3. a reference that stops, a right-angle corner, a hairpin and a cusp: what each controller does;
4. thirty laps of a circle: heading continuity.

Usage: ``python analyses/hardening_report.py [--out reports/hardening.md] [--controllers a,b]``
(about a minute). The controllers default to the paper's pair (the prose of sections 3 and 4 is
about those two); ``--controllers all`` adds every registered one to the tables.
The long-run benchmark is separate: ``python benchmarks/bench_long_run.py``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import wmrctl  # noqa: E402
from wmrctl import load_scenario  # noqa: E402
from wmrctl.cli import main as cli  # noqa: E402
from wmrctl.core.trajectory import make_reference  # noqa: E402
from wmrctl.registry import default_controllers, resolve_names  # noqa: E402
from wmrctl.scenario import with_overrides  # noqa: E402

NOMINAL = {"plant.uncertainty": 0.0, "disturbance": {"kind": "none"}}
SQUARE = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]


def _md_table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def hostile_cases():
    """Run every hostile scenario of tests/cli/test_hardening.py through ``wmrctl simulate``."""
    from test_hardening import HOSTILE

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (text, _needle, case) in enumerate(HOSTILE):
            path = Path(tmp) / "hostile.toml"
            path.write_bytes(text if isinstance(text, bytes) else text.encode())
            err = io.StringIO()
            with contextlib.redirect_stderr(err):
                code = cli.main(["simulate", str(path), "--out", f"{tmp}/out{i}"])
            line = err.getvalue().strip().replace(tmp, "…").replace("|", "\\|")
            line = line.replace("`", "'")
            rows.append((case, code, f"`{line}`"))
    return _md_table(["hostile input", "exit", "stderr (one line)"], rows)


def dt_sweep(controllers):
    rows = []
    base = load_scenario()
    for dt in (0.01, 0.1, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0):
        scenario = with_overrides(base, {"simulation.dt": dt})
        for controller in controllers:
            r = wmrctl.simulate(scenario, controller, engine="direct")
            m, c = r.metrics, r.checks
            rows.append(
                (
                    f"{dt:g}", controller, f"**{r.status}**", f"{c['rho_max']:.4g}",
                    f"{c['integration_error']:.2g}", f"{m['rmse_ss_err_x']:.3g}",
                    f"{m['rmse_ss_err_y']:.3g}",
                )
            )  # fmt: skip
    return _md_table(
        ["dt [s]", "controller", "status", "max ρ", "RK4 error / sample", "rmse_ss err_x [m]",
         "rmse_ss err_y [m]"],
        rows,
    )  # fmt: skip


def stopped_reference(controllers):
    rows = []
    for label, over in (("nominal, start 0.3 m off", {**NOMINAL, "simulation.initial_pose":
                                                     [0.0, -0.3, 0.5]}),
                        ("paper's d(t) and Δ = 0.1", {})):  # fmt: skip
        for controller in controllers:
            scenario = with_overrides(
                load_scenario(),
                {**over, "simulation.duration": 40.0,
                 "reference": {"kind": "waypoints", "points": SQUARE, "speed": 0.3}},
            )  # fmt: skip
            end = make_reference(scenario.reference, 40.0).end_time
            r = wmrctl.simulate(scenario, controller, engine="direct")
            ts = r.timeseries
            after = ts["time"] > end + 5
            e = np.hypot(ts["err_x"], ts["err_y"])
            rows.append(
                (
                    label, controller, r.status, f"{end:.2f}", f"{e.iloc[-1]:.4f}",
                    f"{e[after].max():.4f}", f"{ts['e_theta'].iloc[-1]:.3f}",
                    f"{np.sqrt(np.mean(ts['v'][after] ** 2)):.2g}",
                    f"{np.abs(ts['w'][after]).max():.2g}", f"{np.ptp(ts['theta'][after]):.3f}",
                )
            )  # fmt: skip
    return _md_table(
        ["case", "controller", "status", "stop at [s]", "final abs err [m]",
         "max abs err after stop + 5 s [m]", "final e_θ [rad]", "rms v after [m/s]",
         "max abs w after [rad/s]", "θ drift after [rad]"],
        rows,
    )  # fmt: skip


def corners(controllers):
    rows = []
    cases = (
        ("right angle", [[0, 0], [1, 0], [1, 1]]),
        ("hairpin", [[0, 0], [1, 0], [0, 0.1]]),
        ("cusp (out and back)", [[0, 0], [1, 0], [0, 0]]),
    )
    for label, points in cases:
        for controller in controllers:
            scenario = with_overrides(
                load_scenario(),
                {**NOMINAL, "simulation.duration": 12.0,
                 "reference": {"kind": "waypoints", "points": points, "speed": 0.3}},
            )  # fmt: skip
            r = wmrctl.simulate(scenario, controller, engine="direct")
            ts = r.timeseries
            late = ts["time"] > 8.0
            rows.append(
                (
                    label, controller, r.status, f"{np.abs(ts['w_ref']).max():.3g}",
                    f"{np.abs(np.diff(ts['theta_ref'])).max():.3g}",
                    f"{np.abs(ts['w']).max():.3g}",
                    f"{np.hypot(ts['err_x'], ts['err_y']).max():.3f}",
                    f"{np.abs(ts['e_theta'][late]).max():.3f}", f"{ts['v'].min():.3f}",
                    f"{r.checks['integration_error']:.2g}",
                )
            )  # fmt: skip
    return _md_table(
        ["path", "controller", "status", "max abs w_ref [rad/s]", "max abs Δθ_ref / sample [rad]",
         "max abs w [rad/s]", "max abs err [m]", "max abs e_θ after 8 s [rad]", "min v [m/s]",
         "RK4 error / sample"],
        rows,
    )  # fmt: skip


def laps(controllers):
    rows = []
    for controller in controllers:
        scenario = with_overrides(
            load_scenario(),
            {"simulation.duration": 60.0, "simulation.dt": 0.02,
             "reference": {"kind": "circle", "radius": 1.0, "period": 2.0}},
        )  # fmt: skip
        r = wmrctl.simulate(scenario, controller, engine="direct")
        ts = r.timeseries
        late = ts["time"] > 30
        rows.append(
            (
                controller, r.status,
                f"{(ts['theta_ref'].iloc[-1] - ts['theta_ref'].iloc[0]) / (2 * np.pi):.2f}",
                f"{np.abs(np.diff(ts['e_theta'])).max():.3f}",
                f"{np.abs(ts['e_theta'][late]).max():.3f}",
                f"{np.hypot(ts['err_x'], ts['err_y'])[late].max():.3f}",
            )
        )  # fmt: skip
    return _md_table(
        ["controller", "status", "laps of θ_ref", "max abs Δe_θ / sample [rad]",
         "max abs e_θ after 30 s [rad]", "max abs err after 30 s [m]"],
        rows,
    )  # fmt: skip


def _cli(argv, cwd=None):
    """Run the command line in-process: (exit code, the last stderr line, stdout)."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = cli.main(argv)
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
    return code, (lines[-1] if lines else ""), out.getvalue()


def _cell(text, tmp=""):
    text = text.replace(tmp, "…") if tmp else text
    return "`" + text.replace("|", "\\|").replace("`", "'") + "`" if text else ""


def second_pass():
    """The classes of issue 11 (a new user and a scenario fuzzer), each measured once."""
    import subprocess
    import time

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        for name in ("run 1.5", "a/b.c", "ünïcødé ✓"):
            path = base / "named.toml"
            path.write_text(f'name = "{name}"\n[simulation]\nduration = 1.0\n', "utf-8")
            code, line, _ = _cli(["compare", str(path), "--out", f"{tmp}/n", "--force"])
            rows.append((f"scenario name `{name}` (`wmrctl compare`)", code, _cell(line, tmp)))
        path = base / "newline.toml"
        path.write_text('name = "two\\nlines"\n', "utf-8")
        code, line, _ = _cli(["compare", str(path), "--out", f"{tmp}/nl"])
        rows.append(("scenario name with a line break", code, _cell(line, tmp)))

        path = base / "huge.toml"
        path.write_text("[simulation]\nduration = 2.0\n[backstepping]\nktheta = 1e30\n")
        start = time.perf_counter()
        code, line, _ = _cli(["simulate", str(path), "--controller", "backstepping",
                              "--out", f"{tmp}/h", "--engine", "direct"])  # fmt: skip
        took = time.perf_counter() - start
        rows.append((f"`[backstepping] ktheta = 1e30`, 2 s run (finished in {took:.1f} s)", code,
                     _cell(line[:240] + ("…" if len(line) > 240 else ""), tmp)))  # fmt: skip

        cmd = [sys.executable, "-m", "wmrctl", "compare", "--out", f"{tmp}/pipe", "--engine",
               "direct"]  # fmt: skip
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        proc.stdout.close()  # the reader is gone before wmrctl prints, as `| head -0` would be
        stderr = proc.stderr.read().decode().strip()
        proc.wait(timeout=120)
        rows.append(
            (
                "`wmrctl compare` into a pipe whose reader has closed",
                proc.returncode,
                _cell(stderr.splitlines()[-1] if stderr else "(nothing on stderr)", tmp),
            )
        )

        foreign = base / "mydata"
        foreign.mkdir()
        (foreign / "notes.txt").write_text("mine")
        code, line, _ = _cli(["compare", "--out", str(foreign)])
        rows.append(("`--out` a folder wmrctl did not write, no `--force`", code, _cell(line, tmp)))

        mujoco = base / "blowup.toml"
        mujoco.write_text(
            '[simulation]\nduration = 1.0\n[plant]\nmodel = "mujoco"\n[mujoco]\n'
            "servo_gain = 1e9\ntorque_limit = 1e9\ntimestep = 0.01\n"
        )
        cwd = Path.cwd()
        work = base / "cwd"
        work.mkdir()
        os.chdir(work)
        try:
            code, line, _ = _cli(["simulate", str(mujoco), "--out", f"{tmp}/mj", "--engine",
                                  "direct"])  # fmt: skip
        finally:
            os.chdir(cwd)
        left = sorted(p.name for p in work.iterdir()) or ["nothing"]
        rows.append((f"a MuJoCo run that blows up (files left in the cwd: {', '.join(left)})",
                     code, _cell(line, tmp)))  # fmt: skip

        code, line, out = _cli(["scenario", "--reference", "circle", "--disturbance", "noise"])
        keys = [ln.split("=")[0].strip() for ln in out.splitlines()
                if "=" in ln and not ln.startswith("#")]  # fmt: skip
        rows.append(
            (
                "`wmrctl scenario --reference circle --disturbance noise`",
                code,
                f"a template of {len(keys)} keys, e.g. `{out.splitlines()[0][:60]}`",
            )
        )
        code, line, _ = _cli(["scenario", "--reference", "spiral"])
        rows.append(("`wmrctl scenario --reference spiral`", code, _cell(line, tmp)))
    return _md_table(["case", "exit", "what it prints (last line)"], rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "reports" / "hardening.md"))
    parser.add_argument(
        "--controllers",
        help="comma list of registered controllers or 'all' (default: the paper's pair)",
    )
    args = parser.parse_args(argv)
    try:
        controllers = (
            default_controllers() if args.controllers is None else resolve_names(args.controllers)
        )
    except ValueError as exc:
        parser.error(f"--controllers: {exc}")
    lines = [
        "# Hardening: hostile inputs and hard cases, measured",
        "",
        "Generated by `python analyses/hardening_report.py`; every value below comes from",
        "running wmrctl (direct engine; the python-control loop gives the same numbers,",
        "tests/systems/test_diagram.py).",
        "The cases and the tests that enforce them are listed in `tests/README.md`.",
        "",
        "## 1. Hostile scenarios at the command line (`wmrctl simulate FILE --out DIR`)",
        "",
        "No output folder is created for any of them.",
        "",
        *hostile_cases(),
        "",
        "## 2. Numerical honesty: the paper's scenario at growing dt",
        "",
        "`max ρ`: the largest spectral radius of the loop's linearised one-sample error map",
        "along the reference (`wmrctl.stability`; > 1: locally unstable). `RK4 error / sample`:",
        "the plant step against `solve_ivp` at the hardest samples (`wmrctl.checks`, tolerance",
        "1e-5).",
        "Status `unstable` / `inaccurate` runs keep their metrics but exit with code 3.",
        "",
        *dt_sweep(controllers),
        "",
        "## 3. A reference that stops (square of waypoints, then at rest; eq. (7) is 0/0 there)",
        "",
        "After the last waypoint v_r = w_r = 0. Backstepping becomes v = k_x e_x, w = 0: it stops",
        "steering, so lateral and heading errors are left as they are and d_θ turns the robot",
        "freely. The fuzzy feedback keeps acting on e_y, e_θ (FLC 2) and e_x, ∫e_x (FLC 1).",
        "",
        *stopped_reference(controllers),
        "",
        "## 4. Sharp corners and a cusp (waypoints at 0.3 m/s, nominal plant)",
        "",
        "The spline slows down and turns fast in a hairpin; out-and-back waypoints make it stop",
        "and reverse, so θ_ref jumps by π there (a cusp). Backstepping then sees e_θ = π, where",
        "sin e_θ = 0, and drives the return leg backwards (min v < 0); the fuzzy controller",
        "turns round on the spot.",
        "",
        *corners(controllers),
        "",
        "## 5. Thirty laps of a circle (period 2 s, dt = 0.02 s, paper's d(t) and Δ)",
        "",
        *laps(controllers),
        "",
        "## 6. Second pass: what a new user and a scenario fuzzer found",
        "",
        "Free-text names, extreme values, a closed pipe, foreign folders, MuJoCo's own log and",
        "switching a reference kind. Exit codes: 0 ok, 2 bad input, 3 a run that is not a",
        "result, 141 stdout closed early (as `SIGPIPE` ends a Unix tool).",
        "",
        *second_pass(),
        "",
    ]
    Path(args.out).write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
