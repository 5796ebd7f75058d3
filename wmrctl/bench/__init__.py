"""``wmrctl bench``: every registered controller tuned on equal terms, scored on held-out cases.

* :mod:`~wmrctl.bench.suite`: the versioned suites (``wmr-track-v1`` ships in the package);
* :mod:`~wmrctl.bench.procedure`: tuning on the training family, scoring on the held-out ones;
* :mod:`~wmrctl.bench.scoring`: family scores, ratios to the best, the geometric mean;
* :mod:`~wmrctl.bench.bootstrap`: the paired bootstrap of their intervals;
* :mod:`~wmrctl.bench.output`: the files, the manifest and :func:`compare_manifests`.
"""

from .output import IncomparableError, compare_manifests, read_manifest, write_bench
from .procedure import DEFAULT_BOOTSTRAP, DEFAULT_BUDGET, BenchResult, run_bench
from .suite import DEFAULT_SUITE, Suite, SuiteError, load_suite, shipped_suites

__all__ = [
    "DEFAULT_BOOTSTRAP",
    "DEFAULT_BUDGET",
    "DEFAULT_SUITE",
    "BenchResult",
    "IncomparableError",
    "Suite",
    "SuiteError",
    "compare_manifests",
    "load_suite",
    "read_manifest",
    "run_bench",
    "shipped_suites",
    "write_bench",
]
