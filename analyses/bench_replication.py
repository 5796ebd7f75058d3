"""Do the committed bench v2 verdicts survive other optimiser seeds? (issue 20's replication)

Compares two ``wmrctl bench --suite wmr-track-v2`` results that differ only in their tuning
seeds (the committed ``reports/bench``, seeds 0-4, and a run with ``--seeds 5,6,7,8,9``):

* per track, each controller's rank and overall score with its hierarchical interval in both;
* every pair (track, a, b) of ``pairs.csv`` classified in each result as *a better* (the
  interval of a / b below 1), *b better* (above 1) or *not distinguishable*; the pairs whose
  class changed, and the *flips* (:func:`wmrctl.bench.claims_v2.verdict_flips`: better in one,
  worse in the other), which is what the issue asks never to happen.

Run: ``python analyses/bench_replication.py --first reports/bench --second DIR
[--out reports/bench]`` (writes ``replication.md`` into ``--out``).
"""

from __future__ import annotations

import argparse
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def _seeds(folder):
    with open(Path(folder) / "bench.toml", "rb") as f:
        manifest = tomllib.load(f)
    return manifest["bench"].get("seeds")


def side(lo, hi):
    """The class of a pair from its ratio interval: 'a better', 'b better' or 'not dist.'."""
    return np.where(hi < 1.0, "a better", np.where(lo > 1.0, "b better", "not distinguishable"))


def compare_results(first, second):
    """The two results side by side.

    Returns
    -------
    ranks : pandas.DataFrame
        track, controller, rank/overall/lo/hi of each (suffixes ``_1``, ``_2``).
    pairs : pandas.DataFrame
        track, a, b (each pair once, a ranked above b in the first result), both intervals
        and classes, ``changed`` and ``flipped``.
    """
    from wmrctl.bench.claims_v2 import verdict_flips

    cols = ["track", "controller", "rank", "overall", "overall_lo", "overall_hi"]
    l1 = pd.read_csv(Path(first) / "leaderboard.csv")[cols]
    l2 = pd.read_csv(Path(second) / "leaderboard.csv")[cols]
    ranks = l1.merge(l2, on=["track", "controller"], suffixes=("_1", "_2"))
    p1 = pd.read_csv(Path(first) / "pairs.csv")
    p2 = pd.read_csv(Path(second) / "pairs.csv")
    pairs = p1.merge(p2, on=["track", "a", "b"], suffixes=("_1", "_2"))
    pairs["class_1"] = side(pairs["ratio_lo_1"].to_numpy(), pairs["ratio_hi_1"].to_numpy())
    pairs["class_2"] = side(pairs["ratio_lo_2"].to_numpy(), pairs["ratio_hi_2"].to_numpy())
    # pairs.csv has both orders of every pair: keep a ranked above b in the first result.
    rank = {(t, c): k for t, c, k in zip(l1["track"], l1["controller"], l1["rank"], strict=True)}
    above = [
        rank[(t, a)] < rank[(t, b)]
        for t, a, b in zip(pairs["track"], pairs["a"], pairs["b"], strict=True)
    ]
    pairs = pairs[np.array(above, dtype=bool)].reset_index(drop=True)
    pairs["changed"] = pairs["class_1"] != pairs["class_2"]
    flips = verdict_flips(p1, p2)
    key = set(zip(flips["track"], flips["a"], flips["b"], strict=True))
    pairs["flipped"] = [
        (t, a, b) in key for t, a, b in zip(pairs["track"], pairs["a"], pairs["b"], strict=True)
    ]
    return ranks, pairs


#: The comparisons docs/paper-notes.md draws conclusions from: the proposed controller against
#: its baseline and the leader, and the two ablations.
HEADLINE_PAIRS = (
    ("fuzzy", "backstepping"),
    ("fuzzy", "mpc"),
    ("fuzzy", "fuzzy_no_ff"),
    ("fuzzy", "backstepping_eq9"),
    ("backstepping_eq9", "backstepping"),
)


def _pair(pairs, track, a, b):
    """The row of (a, b) on ``track``, oriented as asked (ratio a / b), or None."""
    for x, y, flip in ((a, b, False), (b, a, True)):
        hit = pairs[(pairs["track"] == track) & (pairs["a"] == x) & (pairs["b"] == y)]
        if not hit.empty:
            row = hit.iloc[0].copy()
            if flip:
                for k in (1, 2):
                    lo, hi = row[f"ratio_lo_{k}"], row[f"ratio_hi_{k}"]
                    row[f"ratio_{k}"] = 1.0 / row[f"ratio_{k}"]
                    row[f"ratio_lo_{k}"], row[f"ratio_hi_{k}"] = 1.0 / hi, 1.0 / lo
            return row
    return None


def _interval(row, k):
    return f"{row[f'ratio_{k}']:.3f} [{row[f'ratio_lo_{k}']:.3f}, {row[f'ratio_hi_{k}']:.3f}]"


def markdown(ranks, pairs, first, second, seeds_1, seeds_2) -> str:
    """The comparison as a page."""
    n_flip = int(pairs["flipped"].sum())
    n_changed = int(pairs["changed"].sum())
    lines = [
        "# Bench v2 with other optimiser seeds: do the verdicts replicate?",
        "",
        f"Written by `python analyses/bench_replication.py --first {first} --second {second}`"
        f": the committed result (tuning seeds {seeds_1}) against the same suite, code and "
        f"cases tuned with seeds {seeds_2}. A pair is *a better* when the 95 % hierarchical "
        "interval of a / b is below 1, *b better* above 1, else *not distinguishable*; a "
        "*flip* is a pair better in one result and worse in the other.",
        "",
        f"**{n_flip} flips** among the {len(pairs)} pairs of both tracks; {n_changed} pairs "
        "change class (better ↔ not distinguishable).",
        "",
    ]
    lines += [
        "## The pairs the attribution rests on",
        "",
        '(docs/paper-notes.md, "What bench v2 measures, and what each result is due to")',
        "",
        f"| track | a | b | a / b, seeds {seeds_1} | a / b, seeds {seeds_2} | same class |",
        "|---|---|---|---|---|---|",
    ]
    for track in dict.fromkeys(ranks["track"]):
        for a, b in HEADLINE_PAIRS:
            row = _pair(pairs, track, a, b)
            if row is None:
                continue
            lines.append(
                f"| {track} | {a} | {b} | {_interval(row, 1)} | {_interval(row, 2)} | "
                f"{'yes' if row['class_1'] == row['class_2'] else 'no'} |"
            )
    lines.append("")
    for track in dict.fromkeys(ranks["track"]):
        r = ranks[ranks["track"] == track].sort_values("rank_1")
        lines += [
            f"## Track {track}",
            "",
            f"| controller | rank, seeds {seeds_1} | overall [95 % interval] | rank, seeds "
            f"{seeds_2} | overall [95 % interval] |",
            "|---|---:|---|---:|---|",
        ]
        for _, row in r.iterrows():
            lines.append(
                f"| {row['controller']} | {row['rank_1']} | {row['overall_1']:.3f} "
                f"[{row['overall_lo_1']:.3f}, {row['overall_hi_1']:.3f}] | {row['rank_2']} | "
                f"{row['overall_2']:.3f} [{row['overall_lo_2']:.3f}, {row['overall_hi_2']:.3f}] |"
            )
        p = pairs[(pairs["track"] == track) & pairs["changed"]]
        lines += ["", f"Pairs whose class changed ({len(p)}):", ""]
        if p.empty:
            lines.append("none.")
        else:
            lines += [
                f"| a | b | a / b, seeds {seeds_1} | class | a / b, seeds {seeds_2} | class "
                "| flip |",
                "|---|---|---|---|---|---|---|",
            ]
            for _, row in p.iterrows():
                lines.append(
                    f"| {row['a']} | {row['b']} | {_interval(row, 1)} | {row['class_1']} | "
                    f"{_interval(row, 2)} | {row['class_2']} | "
                    f"{'**yes**' if row['flipped'] else 'no'} |"
                )
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--first", default=str(ROOT / "reports" / "bench"))
    parser.add_argument("--second", required=True, help="the other seeds' result folder")
    parser.add_argument("--out", default=str(ROOT / "reports" / "bench"))
    args = parser.parse_args(argv)
    for folder in (args.first, args.second):
        for name in ("leaderboard.csv", "pairs.csv", "bench.toml"):
            if not (Path(folder) / name).is_file():
                print(f"error: {folder}: no {name} (not a bench v2 result)", file=sys.stderr)
                return 2
    if not Path(args.out).is_dir():
        print(f"error: --out {args.out}: not a folder", file=sys.stderr)
        return 2
    ranks, pairs = compare_results(args.first, args.second)
    text = markdown(
        ranks, pairs, _rel(args.first), _rel(args.second),
        _seeds(args.first), _seeds(args.second),
    )  # fmt: skip
    out = Path(args.out) / "replication.md"
    out.write_text(text + "\n", encoding="utf-8")
    print(f"wrote {out}")
    return 0


def _rel(path):
    p = Path(path).resolve()
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return str(path)


if __name__ == "__main__":
    sys.exit(main())
