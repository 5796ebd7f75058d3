"""Without numba (the ``fast`` extra not installed): everything imports and runs on NumPy.

Property: with numba unimportable, ``wmrctl.compiled.kernels`` still imports (the manual and
the docstring checks read it), ``kernel="auto"`` runs the NumPy loop, and ``kernel="numba"`` is
one line saying how to install it; a plug-in with a compiled form (examples/my_controller.py)
loads and runs on NumPy. Run in a fresh interpreter where ``import numba`` fails,
whether or not numba is installed here.
"""

import json
import subprocess
import sys
from pathlib import Path

EXAMPLE = str(Path(__file__).resolve().parents[2] / "examples" / "my_controller.py")

PROBE = r"""
import json, sys
sys.modules["numba"] = None  # import numba now raises ImportError
import wmrctl
from wmrctl.compiled import kernels, loop
from wmrctl.engines.direct import run_loop
from wmrctl.scenario import with_overrides

sc = with_overrides(wmrctl.load_scenario(), {"simulation.duration": 0.5})
wmrctl.load_plugin(sys.argv[1])
out = {"available": loop.available(), "auto": run_loop(sc, "fuzzy").kernel,
       "doc": bool(kernels.run_one.__doc__), "plugin": run_loop(sc, "samson").kernel}
try:
    run_loop(sc, "fuzzy", kernel="numba")
except loop.KernelError as exc:
    out["refused"] = str(exc)
print(json.dumps(out))
"""


def test_without_numba_everything_imports_and_runs_on_numpy():
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, EXAMPLE], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["available"] is False and out["auto"] == "numpy" and out["doc"]
    assert out["plugin"] == "numpy"
    assert out["refused"] == (
        "kernel 'numba' does not apply to this run: numba is not installed "
        "(pip install 'wmrctl[fast]')"
    )
