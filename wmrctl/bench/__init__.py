"""``wmrctl bench``: every registered controller tuned on equal terms, scored on held-out cases.

The computation only: every function returns a typed result and none draws or writes a file
(the bench folder is :func:`wmrctl.reporting.bench.write_bench`'s).

* :mod:`~wmrctl.bench.suite`: the versioned suites (``wmr-track-v1`` ships in the package);
* :mod:`~wmrctl.bench.procedure`: tuning on the training family, scoring on the held-out ones
  (:class:`BenchResult`);
* :mod:`~wmrctl.bench.scoring`: family scores, ratios to the best, the geometric mean;
* :mod:`~wmrctl.bench.bootstrap`: the paired bootstrap of their intervals;
* :mod:`~wmrctl.bench.manifest`: the manifest of a result and :func:`compare_manifests`;
* :mod:`~wmrctl.bench.claims`: the paper's claims judged on a result (:class:`BenchClaims`).
"""

from .claims import BenchClaims, BenchReportError, bench_claims, result_claims
from .manifest import IncomparableError, compare_manifests, manifest, read_manifest  # noqa: F401
from .procedure import (
    DEFAULT_BOOTSTRAP,
    DEFAULT_BUDGET,
    BenchResult,
    BenchSettings,
    Tuned,
    run_bench,
)
from .scoring import Pair, Scores
from .suite import DEFAULT_SUITE, Suite, SuiteError, load_suite, shipped_suites

__all__ = [
    "DEFAULT_BOOTSTRAP",
    "DEFAULT_BUDGET",
    "DEFAULT_SUITE",
    "BenchClaims",
    "BenchReportError",
    "BenchResult",
    "BenchSettings",
    "IncomparableError",
    "Pair",
    "Scores",
    "Suite",
    "SuiteError",
    "Tuned",
    "bench_claims",
    "compare_manifests",
    "load_suite",
    # not "manifest": as a name of this package it is the function, which shadows the module
    # wmrctl.bench.manifest; the manual documents it there (one entry for one dotted name).
    "read_manifest",
    "result_claims",
    "run_bench",
    "shipped_suites",
]
