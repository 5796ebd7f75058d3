"""checks.shared_verdicts: one sampled-stability check per loop, whatever its initial pose."""

from wmrctl.engines import checks
from wmrctl.scenario import with_overrides


def _counting(monkeypatch):
    calls = []
    original = checks._stability_verdict

    def counted(scenario, controller, params=None):
        calls.append(scenario.simulation.initial_pose)
        return original(scenario, controller, params)

    monkeypatch.setattr(checks, "_stability_verdict", counted)
    return calls


def test_runs_differing_only_in_initial_pose_share_one_verdict(short, monkeypatch):
    """The sampled loop is linearised on the reference, so its verdict cannot depend on where
    the robot starts: inside shared_verdicts two poses cost one check and get the verdict
    computed without the block; another dt (another loop) gets its own; outside the block
    nothing is kept."""
    scenario = with_overrides(short, {"simulation.duration": 2.0})
    moved = with_overrides(scenario, {"simulation.initial_pose": [0.3, -0.2, 0.5]})
    coarse = with_overrides(scenario, {"simulation.dt": 0.05})
    alone = checks.stability_verdict(scenario, "backstepping")
    calls = _counting(monkeypatch)
    with checks.shared_verdicts():
        first = checks.stability_verdict(scenario, "backstepping")
        second = checks.stability_verdict(moved, "backstepping")
        other = checks.stability_verdict(coarse, "backstepping")
    assert first == alone and second == alone
    assert other.rho_max != alone.rho_max
    assert len(calls) == 2
    checks.stability_verdict(moved, "backstepping")
    assert len(calls) == 3


def test_other_gains_are_another_loop(short, monkeypatch):
    """Overrides of the gains change the loop: they are part of the key."""
    scenario = with_overrides(short, {"simulation.duration": 2.0})
    calls = _counting(monkeypatch)
    with checks.shared_verdicts():
        checks.stability_verdict(scenario, "backstepping")
        checks.stability_verdict(scenario, "backstepping", {"bs_kx": 2.0})
    assert len(calls) == 2
