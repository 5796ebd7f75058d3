"""Study 1: control.linearize of the continuous plant (eq. 1) against its analytic Jacobian, along
the reference.

Usage: `python analyses/lin_plant.py [SCENARIO] [--out DIR] [--quick]`; writes its CSV and PNG
files into DIR (default `out/linearization`) and prints its summary. The computation is
`wmrctl.analysis.studies.plant_study`; `wmrctl linearize` runs all four studies.
"""

from pprint import pprint

from _common import findings, setup

from wmrctl.analysis import studies
from wmrctl.reporting.studies import write_study

if __name__ == "__main__":
    scenario, out, quick = setup(__doc__.split("\n\n")[0], "out/linearization")
    result = studies.plant_study(scenario, quick=quick)
    files = write_study(out, result)
    pprint(findings(result), width=100)
    print("wrote", ", ".join(str(out / f) for f in files))
