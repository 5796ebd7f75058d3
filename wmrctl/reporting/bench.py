"""The files of a bench result: :func:`~wmrctl.reporting.bench.write_bench` writes into an
(empty, staged) folder

* ``leaderboard.md``: the ranking in words and tables (rank, controller, overall score with its
  interval, wins, failures, tuned parameters with values and units), which pairs are not
  distinguishable, the families (ratio per controller), skipped families and the versions
  (:mod:`wmrctl.reporting.bench_leaderboard`);
* ``leaderboard.csv``: one row per controller, ranked; ``families.csv``: one row per (family,
  controller), every score and its interval; ``pairs.csv``: every ordered pair's ratio of
  overall scores; ``runs.csv``: every scored run;
* ``tuned/<controller>.toml``: the training scenario with the controller's gains as scored;
* ``ranking.png``: the families × controllers heat map of the ratio and the overall scores with
  their intervals (:mod:`wmrctl.reporting.bench_figure`);
* ``suite.toml``: the suite file as run (``--suite`` takes it back);
* ``bench.toml``: the manifest (:func:`wmrctl.bench.manifest`: suite name and version,
  wmrctl version, every controller's code version, the options), read by
  :func:`wmrctl.bench.compare_manifests`.

Nothing in them depends on the time, the machine's speed or the execution backend: the same
inputs give the same bytes (timings go to the terminal only). The result is computed by
:func:`wmrctl.bench.procedure.run_bench`, which writes nothing.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..bench.manifest import MANIFEST, manifest
from ..registry import get_controller
from ..scenario import scenario_to_toml
from . import plots
from .bench_figure import ranking_figure
from .bench_leaderboard import leaderboard_markdown, params_text

__all__ = ["manifest_toml", "write_bench"]

_FLOAT_FORMAT = "%.12g"
# The first line of every bench.toml; it names the module that wrote it when the committed
# results were made (wmrctl/bench/output.py, now this one) and stays, so that a result
# re-made by this code is the same bytes as the committed one.
_MANIFEST_HEAD = "# Manifest of a wmrctl bench result (wmrctl/bench/output.py)."


def _q(text) -> str:
    # A JSON string is a valid TOML basic string.
    return json.dumps(str(text), ensure_ascii=False)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return _q(v)


def manifest_toml(data) -> str:
    """``bench.toml`` text of a :func:`wmrctl.bench.manifest` dict."""
    lines = [_MANIFEST_HEAD]
    for table in ("bench", "environment"):
        lines += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in data[table].items()]
    for name, values in data["controllers"].items():
        lines += ["", f"[controllers.{_q(name)}]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


def write_bench(result, folder) -> None:
    """Write every file of a bench result into ``folder`` (see the module docstring).

    Parameters
    ----------
    result : wmrctl.bench.procedure.BenchResult
    folder : path-like
        An existing, empty folder (``wmrctl bench`` gives a staged one).
    """
    folder = Path(folder)
    sc = result.scores
    (folder / "leaderboard.md").write_text(leaderboard_markdown(result), encoding="utf-8")
    board = sc.overall.copy()
    board["parameters"] = [len(result.tuned[c].parameters) for c in board["controller"]]
    board["tuned"] = [result.tuned[c].tuned for c in board["controller"]]
    board["gains"] = [params_text(result.tuned[c]) for c in board["controller"]]
    board["version"] = [str(get_controller(c).version) for c in board["controller"]]
    board.to_csv(folder / "leaderboard.csv", index=False, float_format=_FLOAT_FORMAT)
    sc.families.to_csv(folder / "families.csv", index=False, float_format=_FLOAT_FORMAT)
    sc.pairs.to_csv(folder / "pairs.csv", index=False, float_format=_FLOAT_FORMAT)
    result.runs.to_csv(folder / "runs.csv", index=False, float_format=_FLOAT_FORMAT)
    (folder / "tuned").mkdir()
    for c in result.controllers:
        t = result.tuned[c]
        (folder / "tuned" / f"{c}.toml").write_text(
            t.header + scenario_to_toml(t.scenario), encoding="utf-8"
        )
    if result.families:
        plots.save(ranking_figure(result), folder / "ranking.png")
    (folder / "suite.toml").write_text(result.suite.text, encoding="utf-8")
    (folder / MANIFEST).write_text(manifest_toml(manifest(result)), encoding="utf-8")
