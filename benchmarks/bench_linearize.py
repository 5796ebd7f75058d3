"""Speed of ``wmrctl linearize`` (the four linearisation studies): the previous code and this
one side by side in one run, and whether their output folders agree.

Target (issue 22): ``wmrctl linearize`` on the built-in scenario ≤ 20 s on the 2-core machine.
The previous code is run from a temporary ``git worktree`` of ``--old`` (default: the commit
this work started from), the current one from this checkout; both as the command a user runs
(``python -m wmrctl linearize --out ...``), one after the other, with ``uptime`` before each
(the machine is shared). The two output folders are then compared file by file: CSV numbers
(written with 10 significant digits) by their largest relative difference, Markdown by text.
Writes the section ``linearize`` of ``reports/benchmarks.md``.

Run: ``python benchmarks/bench_linearize.py [--old REV] [--quick] [--no-write]``
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _sections import put_section  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The integration commit issue 22's linearisation work started from.
OLD = "1674a06"
TARGET = 20.0


def uptime() -> str:
    out = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout
    return out.strip().split("load average:")[-1].strip()


def run_linearize(code: Path, out: Path, quick: bool) -> tuple[float, str]:
    """Wall time of ``wmrctl linearize`` with the package at ``code``; the load before it."""
    load = uptime()
    env = dict(os.environ, PYTHONPATH=str(code))
    cmd = [sys.executable, "-m", "wmrctl", "linearize", "--out", str(out), "--quiet"]
    t0 = time.perf_counter()
    subprocess.run(cmd + (["--quick"] if quick else []), cwd=code, env=env, check=True)
    return time.perf_counter() - t0, load


def compare_folders(old: Path, new: Path) -> list[tuple[str, str]]:
    """``[(file, verdict)]``: identical, or the largest relative difference of its numbers."""
    rows = []
    for f in sorted(p.name for p in old.iterdir() if p.suffix in (".csv", ".md")):
        a, b = (old / f).read_text(encoding="utf-8"), (new / f).read_text(encoding="utf-8")
        if a == b:
            rows.append((f, "identical"))
            continue
        if f.endswith(".md"):
            changed = sum(x != y for x, y in zip(a.splitlines(), b.splitlines(), strict=False))
            rows.append((f, f"{changed} line(s) differ"))
            continue
        da, db = pd.read_csv(old / f), pd.read_csv(new / f)
        if list(da.columns) != list(db.columns) or len(da) != len(db):
            rows.append((f, "different shape"))
            continue
        worst, where, worst_abs = 0.0, "", 0.0
        for c in da.columns:
            if not pd.api.types.is_numeric_dtype(da[c]):
                if not da[c].equals(db[c]):
                    rows.append((f, f"column {c} differs"))
                continue
            x, y = da[c].to_numpy(float), db[c].to_numpy(float)
            same_nan = np.isnan(x) == np.isnan(y)
            if not same_nan.all():
                rows.append((f, f"column {c}: NaN at different rows"))
            with np.errstate(all="ignore"):
                rel = np.abs(x - y) / np.maximum(np.abs(x), np.abs(y))
            rel = np.where((x == y) | np.isnan(x) | np.isnan(y), 0.0, rel)
            if rel.max() > worst:
                worst, where = float(rel.max()), c
                worst_abs = float(np.nanmax(np.abs(x - y)))
        changed = int(sum((~((da[c] == db[c]) | (da[c].isna() & db[c].isna()))).sum()
                          for c in da.columns))  # fmt: skip
        rows.append((f, f"largest relative difference {worst:.2g} (column {where}; absolute "
                        f"{worst_abs:.2g}); {changed} of {da.size} values differ"))  # fmt: skip
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", default=OLD, help="git revision of the previous code")
    parser.add_argument("--quick", action="store_true", help="time `linearize --quick`")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old_code = tmp / "old"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(old_code),
                        args.old], check=True, capture_output=True)  # fmt: skip
        try:
            t_old, load_old = run_linearize(old_code, tmp / "out_old", args.quick)
            t_new, load_new = run_linearize(ROOT, tmp / "out_new", args.quick)
            diffs = compare_folders(tmp / "out_old", tmp / "out_new")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(old_code)], check=False, capture_output=True)  # fmt: skip
    what = "`wmrctl linearize --quick`" if args.quick else "`wmrctl linearize`"
    met = "met" if t_new <= TARGET else f"missed by {t_new - TARGET:.0f} s"
    lines = [
        "## `wmrctl linearize`: batched LQR design (issue 22)",
        "",
        f"Generated by `python benchmarks/bench_linearize.py{' --quick' if args.quick else ''}`"
        f" (previous code: a `git worktree` of `{args.old}`; both timed in the same run as the "
        "command a user runs, built-in scenario, default engine).",
        "",
        "| code | wall time | load average before (1, 5, 15 min) |",
        "| --- | --- | --- |",
        f"| previous ({args.old}) | {t_old:.1f} s | {load_old} |",
        f"| this checkout | {t_new:.1f} s | {load_new} |",
        "",
        f"{what}: {t_old / t_new:.1f}× faster; target ≤ {TARGET:g} s (full run): "
        f"{met if not args.quick else 'not measured by --quick'}.",
        "",
        "Output folders compared (CSV numbers are written with 10 significant digits):",
        "",
        "| file | previous vs this checkout |",
        "| --- | --- |",
        *(f"| {f} | {v} |" for f, v in diffs),
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        put_section(ROOT / "reports" / "benchmarks.md", "linearize", text)


if __name__ == "__main__":
    main()
