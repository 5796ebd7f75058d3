"""Shared argument handling of the linearisation scripts (scenario path and output folder), and
their terminal summary of a study result."""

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


def findings(result):
    """A study result's numbers for the terminal: its fields, without tables and traces."""
    import dataclasses

    import pandas as pd

    return {
        f.name: getattr(result, f.name)
        for f in dataclasses.fields(result)
        if not isinstance(getattr(result, f.name), pd.DataFrame) and f.name != "traces"
    }
