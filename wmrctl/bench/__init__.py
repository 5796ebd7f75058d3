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

Bench v2 (suite format 2, ``wmr-track-v2``; issue 20):

* :mod:`~wmrctl.bench.suite_v2`: tracks, optimiser seeds, objective, controller plans and
  verdict thresholds (:class:`SuiteV2`; :func:`load_suite` reads both formats);
* :mod:`~wmrctl.bench.procedure_v2`: every track × controller × seed tuned and scored
  (:func:`run_bench_v2`, :class:`BenchResultV2`);
* :mod:`~wmrctl.bench.scoring_v2`: the scores with hierarchical intervals (seeds, then cases);
* :mod:`~wmrctl.bench.claims_v2`: the claims on both tracks (:class:`BenchClaimsV2`).
"""

from .claims import BenchClaims, BenchReportError, bench_claims, result_claims
from .claims_v2 import BenchClaimsV2
from .manifest import IncomparableError, compare_manifests, manifest, read_manifest  # noqa: F401
from .procedure import (
    DEFAULT_BOOTSTRAP,
    DEFAULT_BUDGET,
    BenchResult,
    BenchSettings,
    Tuned,
    run_bench,
)
from .procedure_v2 import BenchResultV2, run_bench_v2
from .scoring import Pair, Scores
from .suite import DEFAULT_SUITE, Suite, SuiteError, load_suite, shipped_suites
from .suite_v2 import SuiteV2

__all__ = [
    "DEFAULT_BOOTSTRAP",
    "DEFAULT_BUDGET",
    "DEFAULT_SUITE",
    "BenchClaims",
    "BenchClaimsV2",
    "BenchReportError",
    "BenchResult",
    "BenchResultV2",
    "BenchSettings",
    "IncomparableError",
    "Pair",
    "Scores",
    "Suite",
    "SuiteError",
    "SuiteV2",
    "Tuned",
    "bench_claims",
    "compare_manifests",
    "load_suite",
    # not "manifest": as a name of this package it is the function, which shadows the module
    # wmrctl.bench.manifest; the manual documents it there (one entry for one dotted name).
    "read_manifest",
    "result_claims",
    "run_bench",
    "run_bench_v2",
    "shipped_suites",
]
