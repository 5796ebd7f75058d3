"""The files of a bench v2 result: :func:`wmrctl.reporting.bench_v2.write_bench_v2` writes into
an (empty, staged) folder

* ``leaderboard.md``: both tracks, the headline first
  (:mod:`wmrctl.reporting.bench_leaderboard_v2`);
* ``leaderboard.csv``: one row per (track, controller), ranked within the track, with the
  hierarchical interval, the seed spread, ``converged`` (seeds converged), ``at_bound`` and the
  gains; ``families.csv``: one row per (track, family, controller); ``pairs.csv``: every
  track's ordered pairs; ``seeds.csv``: the overall score of each seed's gains; ``runs.csv``:
  every scored run (``track`` and ``seed`` columns);
* ``tuning.csv``: one row per tuning (track, controller, seed): converged, why it stopped,
  candidates evaluated, the cap, training J before and after, the bound flags, the gains;
* ``history/<track>/<controller>-seed<k>.csv``: per generation, best, median and spread of the
  population's objective and the best so far;
* ``tuned/<track>/<controller>-seed<k>.toml``: the track's training scenario with the gains as
  scored, headed by its provenance, convergence and bound flags;
* ``ranking-<track>.png``: the heat map and overall scores of each track
  (:func:`wmrctl.reporting.bench_figure.ranking_figure`);
* ``suite.toml`` (the suite as run) and ``bench.toml`` (``wmrctl.bench.manifest.manifest_v2``).

The same inputs give the same bytes on every backend (timings go to the terminal only).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pandas as pd

from ..bench.manifest import MANIFEST, manifest_v2
from ..registry import get_controller
from ..scenario import scenario_to_toml
from . import plots
from .bench import _FLOAT_FORMAT, _q, _toml_value
from .bench_figure import ranking_figure
from .bench_leaderboard import _g
from .bench_leaderboard_v2 import bounds_text, gains_text, leaderboard_markdown_v2

__all__ = ["manifest_toml_v2", "tuning_table", "write_bench_v2"]

_HEAD = "# Manifest of a wmrctl bench v2 result (wmrctl/reporting/bench_v2.py)."


def manifest_toml_v2(data) -> str:
    """``bench.toml`` text of a ``wmrctl.bench.manifest.manifest_v2`` dict."""
    lines = [_HEAD]
    for table in ("bench", "objective", "environment"):
        lines += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in data[table].items()]
    for group in ("tracks", "controllers"):
        for name, values in data[group].items():
            lines += ["", f"[{group}.{_q(name)}]"]
            lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


def tuning_table(result) -> pd.DataFrame:
    """``tuning.csv``: one row per (track, controller, seed) tuning."""
    rows = []
    for (track, c, s), t in result.tuned.items():
        rows.append(
            {
                "track": track,
                "controller": c,
                "seed": s,
                "tuned": t.tuned,
                "converged": t.converged,
                "stop_reason": t.stop_reason,
                "evaluations": t.evaluations,
                "budget": t.budget,
                "start_objective": t.start_objective,
                "best_objective": t.best_objective,
                "at_bound": "; ".join(f"{k} {v}" for k, v in t.at_bound.items()),
                "gains": ", ".join(
                    f"{p.name} = {_g(float(v), 6)}"
                    for p, v in zip(t.parameters, t.values, strict=True)
                ),
            }
        )
    return pd.DataFrame(rows)


def _caps_text(settings):
    """The caps of a v2 result's tunings, for a figure's title (one per controller)."""
    caps = sorted(set(settings["budgets"].values()))
    if len(caps) == 1:
        return f"budget {caps[0]} each"
    seeds = len(settings["seeds"])
    return f"caps of {caps[0]}-{caps[-1]} candidates (tuning.csv), {seeds} seeds each"


def _track_view(result, track):
    """What :func:`ranking_figure` reads, for one track."""
    fam = result.scores.families
    return SimpleNamespace(
        scores=SimpleNamespace(
            overall=result.scores.board(track), families=fam[fam["track"] == track]
        ),
        families=result.families[track],
        settings=SimpleNamespace(budget=_caps_text(result.settings), tune=result.settings["tune"]),
        suite=SimpleNamespace(
            name=f"{result.suite.name}, track {track}", version=result.suite.version
        ),
    )


def write_bench_v2(result, folder) -> None:
    """Write every file of a bench v2 result into ``folder`` (see the module docstring).

    Parameters
    ----------
    result : wmrctl.bench.procedure_v2.BenchResultV2
    folder : path-like
        An existing, empty folder (``wmrctl bench`` gives a staged one).
    """
    folder = Path(folder)
    sc = result.scores
    (folder / "leaderboard.md").write_text(leaderboard_markdown_v2(result), encoding="utf-8")
    board = sc.overall.copy()
    board["converged"] = [
        result.converged(t, c)[0] for t, c in zip(board["track"], board["controller"], strict=True)
    ]
    board["seeds"] = len(result.seeds)
    board["at_bound"] = [
        bounds_text(result, t, c) for t, c in zip(board["track"], board["controller"], strict=True)
    ]
    pairs = list(zip(board["track"], board["controller"], strict=True))
    board["parameters"] = [len(result.tuned[(t, c, result.seeds[0])].parameters) for t, c in pairs]
    board["gains"] = [
        gains_text(result, t, c) for t, c in zip(board["track"], board["controller"], strict=True)
    ]
    board["version"] = [str(get_controller(c).version) for c in board["controller"]]
    board.to_csv(folder / "leaderboard.csv", index=False, float_format=_FLOAT_FORMAT)
    sc.families.to_csv(folder / "families.csv", index=False, float_format=_FLOAT_FORMAT)
    sc.pairs.to_csv(folder / "pairs.csv", index=False, float_format=_FLOAT_FORMAT)
    sc.seeds.to_csv(folder / "seeds.csv", index=False, float_format=_FLOAT_FORMAT)
    result.runs.to_csv(folder / "runs.csv", index=False, float_format=_FLOAT_FORMAT)
    tuning_table(result).to_csv(folder / "tuning.csv", index=False, float_format=_FLOAT_FORMAT)
    for (track, c, s), t in result.tuned.items():
        for sub in ("tuned", "history"):
            (folder / sub / track).mkdir(parents=True, exist_ok=True)
        (folder / "tuned" / track / f"{c}-seed{s}.toml").write_text(
            t.header + scenario_to_toml(t.scenario), encoding="utf-8"
        )
        t.generations.to_csv(
            folder / "history" / track / f"{c}-seed{s}.csv", index=False,
            float_format=_FLOAT_FORMAT,
        )  # fmt: skip
    for t in result.suite.tracks:
        if result.families[t.name]:
            plots.save(
                ranking_figure(_track_view(result, t.name)), folder / f"ranking-{t.name}.png"
            )
    (folder / "suite.toml").write_text(result.suite.text, encoding="utf-8")
    (folder / MANIFEST).write_text(manifest_toml_v2(manifest_v2(result)), encoding="utf-8")
