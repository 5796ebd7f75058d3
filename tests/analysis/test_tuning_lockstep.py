"""Seeds in lock-step (wmrctl.analysis.tuning_lockstep): every seed's generations simulated as
one batch give each seed the search it makes alone, and a failure ends every seed."""

import numpy as np
import pytest

from wmrctl.analysis import tuning_lockstep
from wmrctl.analysis.tuning import Convergence, tune
from wmrctl.analysis.tuning_seeds import tune_seeds
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.scenario import with_overrides


@pytest.fixture(scope="module")
def short():
    """The paper scenario cut to 2 s, with analyses/tuning.toml's robot limits."""
    return with_overrides(
        load_scenario(), {"simulation.duration": 2.0, "robot.v_max": 1.0, "robot.w_max": 4.0}
    )


def test_each_seed_searches_as_it_does_alone(short):
    """The union batch changes only how the runs are grouped: each seed evaluates the same
    candidates in the same order as tuning alone, with costs equal to round-off (a run's
    arithmetic does not depend on its neighbours, up to the BLAS kernels' blocking), and the
    same best gains; one seed stopping early (convergence) leaves the others searching."""
    options = {"population": 6, "training_runs": 2, "training_seed": 7,
               "convergence": Convergence(window=2, rel_improvement=0.5, spread=10.0)}  # fmt: skip
    seeds = (0, 1, 2)
    together = tune_seeds(short, "backstepping", 30, seeds, lockstep=True, **options)
    alone = [tune(short, "backstepping", 30, s, **options) for s in seeds]
    names = ["kx", "ky", "ktheta"]
    for a, b in zip(together, alone, strict=True):
        assert len(a.history) == len(b.history)
        assert a.converged == b.converged and a.stop_reason == b.stop_reason
        np.testing.assert_allclose(a.history[names], b.history[names], rtol=1e-12)
        np.testing.assert_allclose(a.history["objective"], b.history["objective"], rtol=1e-12)
        np.testing.assert_allclose(a.best, b.best, rtol=1e-12)
    # The rule above stops the searches before the cap: a seed leaves the lock-step.
    assert any(r.converged for r in together)


def test_a_bad_option_is_the_callers_error_and_nothing_hangs(short):
    """A bad option fails every seed's tune; the caller gets tune's own one-line error."""
    with pytest.raises(ValueError, match="budget"):
        tune_seeds(short, "backstepping", 3, (0, 1), lockstep=True, population=5)
    with pytest.raises(ValueError, match="progress"):
        tune_seeds(short, "backstepping", 10, (0, 1), lockstep=True, population=5,
                   progress=lambda n, best: None)  # fmt: skip


def test_a_failing_batch_ends_every_seed(short, monkeypatch):
    """An error in the shared batch reaches the caller once, and the other seeds' threads end
    (they are not left waiting for rows that will never come)."""

    def broken(*args, **kwargs):
        raise RuntimeError("engine failed")

    monkeypatch.setattr(tuning_lockstep, "evaluate_cases", broken)
    with pytest.raises(RuntimeError, match="engine failed"):
        tune_seeds(short, "backstepping", 10, (0, 1, 2), lockstep=True, population=5,
                   training_runs=2)  # fmt: skip
