"""Study 3: both closed loops linearised about zero error along the reference: eigenvalues, natural
frequency, damping.

Usage: `python analyses/lin_closed_loop.py [SCENARIO] [--out DIR] [--quick]`; writes its CSV and
PNG files into DIR (default `out/linearization`) and prints its summary. The computation is
`wmrctl.analysis.studies.closed_loop_study`; `wmrctl linearize` runs all four studies.
"""

from pprint import pprint

from _common import findings, setup

from wmrctl.analysis import studies
from wmrctl.reporting.studies import write_study

if __name__ == "__main__":
    scenario, out, quick = setup(__doc__.split("\n\n")[0], "out/linearization")
    result = studies.closed_loop_study(scenario, quick=quick)
    files = write_study(out, result)
    pprint(findings(result), width=100)
    print("wrote", ", ".join(str(out / f) for f in files))
