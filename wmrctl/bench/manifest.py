"""The manifest of a bench result, and the comparison of two results.

:func:`manifest` is what ``bench.toml`` holds (written by :func:`wmrctl.reporting.bench.
write_bench`): the suite's name and version, the wmrctl version, every controller's code
version and the options. :func:`compare_manifests` says whether two results can be compared.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from .._version import __version__
from ..analysis.objective import ObjectiveV2
from ..registry import get_controller

__all__ = [
    "MANIFEST",
    "MANIFEST_FORMAT",
    "IncomparableError",
    "compare_manifests",
    "manifest",
    "manifest_v2",
    "read_manifest",
]

#: The manifest's file name in a result folder.
MANIFEST = "bench.toml"
#: Version of the manifest's layout.
MANIFEST_FORMAT = 1


class IncomparableError(ValueError):
    """Two bench results that cannot be compared (one line saying why)."""


def manifest(result) -> dict:
    """The manifest of a result as a dict (what ``bench.toml`` holds).

    Parameters
    ----------
    result : wmrctl.bench.procedure.BenchResult

    Returns
    -------
    dict
        Tables ``bench`` (suite, versions, controllers, families, skipped, the settings),
        ``environment`` (numpy and scipy versions) and ``controllers`` (per controller: code
        version, tuned, number of parameters), in the order ``bench.toml`` writes them.
    """
    import numpy
    import scipy

    return {
        "bench": {
            "format": MANIFEST_FORMAT,
            "suite": result.suite.name,
            "suite_version": result.suite.version,
            "wmrctl_version": __version__,
            "controllers": list(result.controllers),
            "families": list(result.families),
            "skipped": list(result.skipped),
            **result.settings.as_dict(),
        },
        "environment": {"numpy": numpy.__version__, "scipy": scipy.__version__},
        "controllers": {
            c: {
                "version": str(get_controller(c).version),
                "tuned": bool(result.tuned[c].tuned),
                "parameters": len(result.tuned[c].parameters),
            }
            for c in result.controllers
        },
    }


def read_manifest(where) -> dict:
    """The manifest of a result folder (or of a ``bench.toml`` file).

    Raises
    ------
    IncomparableError
        One line if the file cannot be read or is not TOML.
    """
    path = Path(where)
    if path.is_dir():
        path = path / MANIFEST
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise IncomparableError(
            f"{path}: cannot read the manifest: {exc.strerror or exc}"
        ) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise IncomparableError(f"{path}: not a bench manifest: {exc}") from None


def compare_manifests(a, b) -> tuple[str, ...]:
    """Check that two bench results can be compared; return the controllers they share.

    Comparable: the same suite name and version, the same procedure (budget, population, seed
    of the optimiser, tuned or not, objective weights) and, for every controller both ran, the
    same code version (``Controller.version``).

    Parameters
    ----------
    a, b : dict or path
        Manifests (:func:`manifest`) or result folders / ``bench.toml`` files.

    Returns
    -------
    tuple of str
        The controllers both ran, in the order of ``a``.

    Raises
    ------
    IncomparableError
        One line naming the first difference.
    """
    a = a if isinstance(a, dict) else read_manifest(a)
    b = b if isinstance(b, dict) else read_manifest(b)
    fa, fb = (m.get("bench", {}).get("format", 1) for m in (a, b))
    if fa != fb:
        raise IncomparableError(f"different bench formats: {fa} and {fb}")
    if fa == 2:
        return _compare_v2(a, b)
    try:
        ba, bb = a["bench"], b["bench"]
        if ba["suite"] != bb["suite"]:
            raise IncomparableError(f"different suites: {ba['suite']} and {bb['suite']}")
        if ba["suite_version"] != bb["suite_version"]:
            raise IncomparableError(
                f"suite {ba['suite']}: version {ba['suite_version']} and version "
                f"{bb['suite_version']} are different suites"
            )
        for key in ("budget", "population", "tune", "effort_weight", "limit_weight"):
            if ba[key] != bb[key]:
                raise IncomparableError(
                    f"different procedures: {key} = {ba[key]!r} and {bb[key]!r}"
                )
        # The v2 objective's keys; a v1 result has none of them (its objective reads "v1").
        for key in ("objective", *ObjectiveV2.WEIGHTS, "limit_tolerance"):
            default = "v1" if key == "objective" else None
            va, vb = ba.get(key, default), bb.get(key, default)
            if va != vb:
                raise IncomparableError(f"different procedures: {key} = {va!r} and {vb!r}")
        shared = tuple(c for c in ba["controllers"] if c in bb["controllers"])
        for c in shared:
            va, vb = a["controllers"][c]["version"], b["controllers"][c]["version"]
            if va != vb:
                raise IncomparableError(
                    f"controller {c}: code version {va} and version {vb} are different controllers"
                )
    except KeyError as exc:
        raise IncomparableError(f"not a bench manifest: no {exc}") from None
    return shared


def manifest_v2(result) -> dict:
    """The manifest of a bench v2 result (``bench.toml``, ``[bench] format = 2``).

    Parameters
    ----------
    result : wmrctl.bench.procedure_v2.BenchResultV2

    Returns
    -------
    dict
        Tables ``bench`` (suite, versions, controllers, tracks, seeds, the settings),
        ``objective`` (the suite's ``[objective]``), ``tracks`` (per track: the families
        scored and skipped, headline), ``environment`` and ``controllers`` (per controller:
        code version, tuned, number of parameters, its budget cap).
    """
    import numpy
    import scipy

    s = result.settings
    return {
        "bench": {
            "format": 2,
            "suite": result.suite.name,
            "suite_version": result.suite.version,
            "wmrctl_version": __version__,
            "controllers": list(result.controllers),
            "tracks": [t.name for t in result.suite.tracks],
            "seeds": list(s["seeds"]),
            "population": s["population"],
            "tune": s["tune"],
            "bootstrap": s["bootstrap"],
            "bootstrap_seed": s["bootstrap_seed"],
        },
        "objective": dict(s["objective"]),
        "tracks": {
            t.name: {
                "headline": t is result.suite.headline,
                "families": list(result.families[t.name]),
                "skipped": [f for (tr, f) in result.skipped if tr == t.name],
            }
            for t in result.suite.tracks
        },
        "environment": {"numpy": numpy.__version__, "scipy": scipy.__version__},
        "controllers": {
            c: {
                "version": str(get_controller(c).version),
                "tuned": bool(
                    result.tuned[(result.suite.tracks[0].name, c, result.seeds[0])].tuned
                ),
                "parameters": len(
                    result.tuned[(result.suite.tracks[0].name, c, result.seeds[0])].parameters
                ),
                "budget": int(s["budgets"][c]),
            }
            for c in result.controllers
        },
    }


def _compare_v2(a, b) -> tuple[str, ...]:
    """:func:`compare_manifests` of two format-2 manifests."""
    try:
        ba, bb = a["bench"], b["bench"]
        for key in ("suite", "suite_version"):
            if ba[key] != bb[key]:
                raise IncomparableError(f"different suites: {key} {ba[key]!r} and {bb[key]!r}")
        for key in ("population", "tune", "seeds"):
            if ba[key] != bb[key]:
                raise IncomparableError(
                    f"different procedures: {key} = {ba[key]!r} and {bb[key]!r}"
                )
        if a["objective"] != b["objective"]:
            raise IncomparableError("different procedures: [objective] differs")
        shared = tuple(c for c in ba["controllers"] if c in bb["controllers"])
        for c in shared:
            ca, cb = a["controllers"][c], b["controllers"][c]
            for key in ("version", "budget"):
                if ca[key] != cb[key]:
                    raise IncomparableError(
                        f"controller {c}: {key} {ca[key]!r} and {cb[key]!r} differ"
                    )
    except KeyError as exc:
        raise IncomparableError(f"not a bench manifest: no {exc}") from None
    return shared
