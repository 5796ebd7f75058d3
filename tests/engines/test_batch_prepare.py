"""The batch engine's phase before the first step: every run's scenario validated, cheaper.

``run_batches`` checks the cases once per batch (was: once per run), validates runs with equal
values once, computes the divergence bounds once for every controller, and reports the phase's
progress (``Execution.prepare``). The numbers and the one-line errors are the same as before;
the speed is measured by ``benchmarks/bench_case_validation.py`` (no timing here).
"""

import numpy as np
import pytest

from wmrctl.analysis.montecarlo import configure, run_study, sample_cases
from wmrctl.core.trajectory import make_reference
from wmrctl.engines import batch
from wmrctl.engines.direct import divergence_bound
from wmrctl.engines.execution import Execution
from wmrctl.scenario import ScenarioError, with_overrides


def test_the_divergence_bounds_are_the_definition_bit_for_bit(paper):
    """``_divergence_bounds`` (``hypot`` only near the largest squared distance) equals
    ``divergence_bound`` run by run, exactly: random poses, poses on the reference (ties and a
    zero distance) and far away (the 10 m floor does not apply), on two references."""
    rng = np.random.default_rng(0)
    for sc in (paper, with_overrides(paper, {"reference": {"kind": "circle", "radius": 1.0}})):
        ref = make_reference(sc.reference, sc.simulation.duration)(sc.times)
        poses = np.concatenate([
            rng.uniform(-3, 3, (40, 3)),
            np.column_stack([ref.x[::600], ref.y[::600], np.zeros(ref.x[::600].size)]),
            [[1e6, -1e6, 0.0], [0.0, 0.0, 0.0]],
        ])  # fmt: skip
        runs = [with_overrides(sc, {"simulation.initial_pose": list(p)}) for p in poses]
        got = batch._divergence_bounds(sc, runs)
        xy = {"x_ref": ref.x, "y_ref": ref.y}
        want = np.array([divergence_bound(s, xy) for s in runs])
        assert got.tobytes() == want.tobytes()


def test_runs_with_equal_values_share_one_validated_scenario_equal_to_case_scenario(short):
    """Each run's scenario equals ``case_scenario`` (the definition of a run); runs with the
    same values are one object (validated once), runs with other values are not."""
    cases = {"plant.uncertainty": [0.1, 0.2, 0.1, 0.1], "fuzzy.kv": [1.0, 1.0, 1.0, 2.0]}
    runs = batch._case_scenarios(short, cases, 4)
    for i, run in enumerate(runs):
        assert run == batch.case_scenario(short, cases, i)
    assert runs[0] is runs[2] and runs[0] is not runs[3] and runs[0] is not runs[1]


def test_a_bad_value_names_its_first_run_as_before(short):
    """The one-line error names the first run with the bad value, also when an earlier run
    had another bad-free value and a later run repeats the bad one."""
    cases = {"plant.uncertainty": [0.0, 0.1, -2.0, 0.1, -2.0]}
    with pytest.raises(ScenarioError, match=r"run 2: \[plant\] uncertainty: must be > -1") as e:
        batch.run_batch(short, "fuzzy", cases)
    assert "\n" not in str(e.value)


def test_prepare_counts_every_run_before_the_first_step(paper):
    """``Execution.prepare`` is called with the runs validated, in all ``n_runs`` per batch
    (steps of ``PREPARE_STEP`` and the rest), before any run-step is reported; the study's
    results do not depend on it."""
    sc = configure(
        with_overrides(paper, {"simulation.duration": 0.5}), 2 * batch.PREPARE_STEP + 7, 3
    )
    events = []
    study = run_study(
        sc, controllers=["backstepping"],
        execution=Execution(
            workers=1,
            prepare=lambda n: events.append(("prepare", n)),
            progress=lambda n: events.append(("step", n)),
        ),
    )  # fmt: skip
    prepared = [n for kind, n in events if kind == "prepare"]
    assert prepared == [batch.PREPARE_STEP, batch.PREPARE_STEP, 7]
    first_step = next(i for i, (kind, _) in enumerate(events) if kind == "step")
    assert all(kind == "prepare" for kind, _ in events[:first_step])
    again = run_study(sc, controllers=["backstepping"], execution=Execution(workers=1))
    assert study.runs.equals(again.runs)
    assert sample_cases(sc).keys() == study.cases.keys()
