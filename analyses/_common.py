"""Shared argument handling of the linearisation scripts (scenario path and output folder)."""

import argparse
from pathlib import Path

from wmrctl import load_scenario


def setup(description, default_out):
    """Parse ``[SCENARIO] [--out DIR] [--quick]``; return the scenario, the folder, quick."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("scenario", nargs="?", help="scenario TOML (default: the built-in one)")
    p.add_argument("--out", default=default_out, help=f"output folder (default {default_out})")
    p.add_argument("--quick", action="store_true", help="coarse grids, short runs")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    return load_scenario(args.scenario), out, args.quick
