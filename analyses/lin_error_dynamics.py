"""Study 2: eq. (5) linearised about zero error, FD check against the simulated error map,
controllability rank (and its loss where the reference stops).

Usage: `python analyses/lin_error_dynamics.py [SCENARIO] [--out DIR] [--quick]`; writes its CSV and
PNG files into DIR (default `out/linearization`) and prints its summary. The computation is
`wmrctl.analysis.studies.error_dynamics_study`; `wmrctl linearize` runs all four studies.
"""

from pprint import pprint

from _common import findings, setup

from wmrctl.analysis import studies
from wmrctl.reporting.studies import write_study

if __name__ == "__main__":
    scenario, out, quick = setup(__doc__.split("\n\n")[0], "out/linearization")
    result = studies.error_dynamics_study(scenario, quick=quick)
    files = write_study(out, result)
    pprint(findings(result), width=100)
    print("wrote", ", ".join(str(out / f) for f in files))
