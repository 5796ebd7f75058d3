"""Linearisations: plant vs eq. (1)'s Jacobian, eq. (5) vs the simulated error map,
controllability, every registered controller's closed loop (analytic vs control.linearize), the
one sampled-loop map vs the ZOH model, and the sampled-data stability boundary vs simulation."""

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.linalg import expm

import wmrctl
from wmrctl.analysis import linearize as L
from wmrctl.analysis import studies
from wmrctl.analysis.stability import stability_boundary
from wmrctl.controllers import Command, Controller, Presentation
from wmrctl.controllers.fuzzy import make_flcs
from wmrctl.controllers.scenarios import load_scenario
from wmrctl.core.trajectory import make_reference
from wmrctl.registry import (
    controller_names,
    get_controller,
    register_controller,
    unregister_controller,
)
from wmrctl.reporting.studies import study_outputs, summary_markdown
from wmrctl.scenario import with_overrides
from wmrctl.scenario.schema import Section, key
from wmrctl.systems import stability as S

ANALYTIC = [n for n in controller_names() if get_controller(n).analysis.linearization is not None]
#: Laws that plan over a horizon of the reference ahead (``mpc``): their analytic hook is the
#: frozen-time model (the reference held over the horizon), exact on a line and a circle, while
#: the block sees the lemniscate's reference change over the horizon (1.5 s), beyond these
#: tests' 1e-4; their own tests check the hook on a circle (tests/controllers/test_mpc.py).
FROZEN = [n for n in ANALYTIC if n != "mpc"]


@pytest.fixture(scope="module")
def paper():
    return load_scenario()


@pytest.fixture(scope="module")
def line(paper):
    """A straight reference: constant v_r, w_r = 0, so the error dynamics are time-invariant."""
    return with_overrides(paper, {"reference": {"kind": "line"}})


def test_plant_linearization_equals_analytic_jacobian(paper):
    """control.linearize of the continuous plant equals eq. (1)'s Jacobian to 1e-6, with Δ."""
    table = L.plant_linearization(paper, np.linspace(0.0, 30.0, 9))
    assert paper.plant.uncertainty != 0  # the (1 + Δ) factor is exercised
    assert table[["max_abs_dA", "max_abs_dB", "max_abs_dBd"]].to_numpy().max() <= 1e-6


@pytest.mark.parametrize("kind", ["lemniscate", "circle", "waypoints"])
def test_error_jacobians_match_finite_differences_of_simulated_error_map(paper, kind):
    """A(t), B(t) of eq. (5) equal the FD linearisation of plant step + eq. (4), at e = 0."""
    sc = with_overrides(paper, {"reference": {"kind": kind}})
    ref = make_reference(sc.reference, 20.0)
    # Interior points (a waypoint reference starts and stops at 0 and 10 s: kinks in time).
    for t in (1.3, 4.0, 7.7):
        A_fd, B_fd = L.error_map_jacobians(ref, t)
        r = ref(t)
        A, B = L.error_jacobians(r.v, r.w)
        assert abs(r.w) > 1e-3 or kind == "waypoints"  # a turning reference: w_r terms matter
        np.testing.assert_allclose(A_fd, A, atol=1e-6)
        np.testing.assert_allclose(B_fd, B, atol=1e-6)


def test_controllability_rank_drops_exactly_where_the_reference_stands_still(paper):
    """Rank [B AB A²B] is 3 while the reference moves, 2 exactly where v_r = w_r = 0 (e_y lost)."""
    ref, horizon = studies.stopping_reference(paper)
    t = np.union1d(np.linspace(0.0, horizon, 61), [ref.end_time])
    table = L.error_dynamics_table(ref, t, "stop", fd_every=10**6)
    still = (table["v_ref"] ** 2 <= studies.STILL_SPEED_SQ) & (table["w_ref"] == 0)
    assert still.sum() >= 5 and (~still).sum() >= 20  # both cases are present
    assert ((table["rank"] == 2) == still).all()
    assert ((table["rank"] == 3) == ~still).all()
    lost = table.loc[still, ["dir_e_x", "dir_e_y", "dir_e_theta"]].to_numpy()
    np.testing.assert_allclose(np.abs(lost), [[0.0, 1.0, 0.0]] * len(lost), atol=1e-12)
    moving = L.error_dynamics_table(make_reference(paper.reference, 60.0), t * 4, "lem", 4, 10**6)
    assert (moving["rank"] == 3).all()


@pytest.mark.parametrize("controller", FROZEN)
def test_analytic_linearisation_equals_control_linearize_of_the_controller_block(paper, controller):
    """For every registered controller with an analytic linearisation: the sampled ZOH loop
    closed with it has the eigenvalues of the same loop closed with control.linearize of the
    controller's own python-control block (its memory states add only eigenvalues ~0). The
    tolerance 1e-4 covers python-control's finite-difference step (1e-6) through gains ~1/dt."""
    t = np.array([0.0, 3.1, 11.0, 19.5])
    dt = paper.simulation.dt
    analytic = L.sampled_closed_loop(paper, controller, t, dt)
    numeric = L.sampled_closed_loop(paper, controller, t, dt, numeric=True)
    for a, n in zip(analytic, numeric, strict=True):
        assert L.match_eigenvalues(a, n) < 1e-4
        assert abs(L.spectral_radius(a) - L.spectral_radius(n)) < 1e-4


def test_backstepping_eigenvalues_on_a_straight_reference(line):
    """w_r = 0: eigenvalues −k_x and the roots of s² + v k_θ s + v² k_y (Kanayama law)."""
    bs, v = line.backstepping, line.reference.speed
    lam = np.sort_complex(np.linalg.eigvals(L.closed_loop_matrix(line, "backstepping", [0.0])[0]))
    expected = np.sort_complex(np.r_[-bs.kx, np.roots([1.0, v * bs.ktheta, v * v * bs.ky])])
    np.testing.assert_allclose(lam, expected, atol=1e-12)


def test_fuzzy_linearisation_is_stabilising_with_the_table_sign(paper):
    """The FLC slopes at the origin are negative (tables as printed); with TABLE_SIGN the
    linearised fuzzy loop has every eigenvalue in the open left half-plane along the path."""
    flc_v = make_flcs(paper.fuzzy)[0]
    assert all(d < 0 for d in flc_v.slopes())
    t = np.linspace(0.0, 30.0, 31)
    lam = np.linalg.eigvals(L.closed_loop_matrix(paper, "fuzzy", t))
    assert lam.real.max() < 0


def test_expm_batch_matches_scipy():
    """The vectorised matrix exponential agrees with scipy.linalg.expm, small and large norms."""
    rng = np.random.default_rng(1)
    M = rng.normal(size=(20, 6, 6)) * np.geomspace(1e-3, 5.0, 20)[:, None, None]
    ref = np.stack([expm(m) for m in M])
    scale = np.abs(ref).max(axis=(-1, -2), keepdims=True)
    assert np.max(np.abs(L.expm_batch(M) - ref) / scale) < 1e-12


@pytest.mark.parametrize("controller", FROZEN)
def test_zoh_model_matches_the_one_sampled_loop_map(paper, controller):
    """ρ of the frozen-time ZOH error model equals ρ of the one linearisation of the sampled
    loop (ct.linearize of the python-control closed loop, error coordinates), both about perfect
    tracking by the nominal loop: the reference turns by w_r·dt within a sample, which the frozen
    model ignores, an O(dt²) difference ~1e-5 at dt = 0.01 s."""
    ref = make_reference(paper.reference, 60.0)
    dt = paper.simulation.dt
    for t in (2.0, 9.0):
        rho_loop = S.spectral_radius(S.sampled_error_map(paper, controller, round(t / dt)))
        rho_zoh = L.rho_along(paper, controller, [t], dt, 1.0, ref)[0]
        assert abs(rho_loop - rho_zoh) < 1e-4


def test_the_sampled_loop_map_ignores_model_error_and_disturbance(paper):
    """One operating point: perfect tracking by the nominal loop. The map of a scenario with
    Δ = 0.1 and a disturbance equals the map of the same scenario without them (the check and
    the studies linearise the same loop)."""
    assert paper.plant.uncertainty != 0
    clean = with_overrides(paper, {"plant.uncertainty": 0.0, "disturbance": {"kind": "none"}})
    for c in ("fuzzy", "backstepping"):
        # Δ and d(t) never enter the map's arithmetic (the same path): bit-exact.
        np.testing.assert_array_equal(
            S.sampled_error_map(paper, c, 300), S.sampled_error_map(clean, c, 300)
        )


def test_sampled_boundary_of_backstepping_has_its_closed_form(line):
    """On a line the backstepping boundary is min(2/k_x, 2 k_θ/(v k_y)) (ZOH e_x and pair)."""
    bs, v = line.backstepping, line.reference.speed
    dt_star, _ = L.stability_boundary(line, "backstepping", [0.0], np.geomspace(0.01, 10, 40))
    assert dt_star == pytest.approx(min(2.0 / bs.kx, 2.0 * bs.ktheta / (v * bs.ky)), rel=1e-6)


@pytest.mark.parametrize("controller", ["backstepping", "fuzzy"])
def test_sampled_boundary_agrees_with_simulation(line, controller):
    """The eigenvalue boundary dt* decides simulation: a small perturbation of the nominal
    sampled loop decays at 0.9·dt* and grows at 1.1·dt* (line: time-invariant, so exact)."""
    dt_star, _ = L.stability_boundary(line, controller, [0.0], np.geomspace(0.01, 10, 40))
    assert np.isfinite(dt_star)
    short = with_overrides(line, {"simulation.duration": 40.0})
    below, *_ = studies.perturbation_growth(short, controller, 0.9 * dt_star, engine="direct")
    above, *_ = studies.perturbation_growth(short, controller, 1.1 * dt_star, engine="direct")
    assert below < 1.0 < above


# A controller with no analytic linearisation, defined here as a user would (one state, so
# the numeric path must handle a state update that sees the command sent).


@dataclass(frozen=True)
class _PConfig(Section):
    """Proportional law with a first-order filtered e_x (test controller)."""

    kx: float = key(1.0, "1/s", "gain on e_x")
    ky: float = key(4.0, "1/m^2", "gain on e_y, times v_r")
    kt: float = key(2.0, "1/m", "gain on e_theta, times v_r")
    a: float = key(0.5, "", "pole of the e_x filter")


def _p_law(step):
    g, r = step.gains, step.reference
    v = r.v * np.cos(step.e_theta) + g["kx"] * step.state["ex_filtered"]
    w = r.w + r.v * (g["ky"] * step.e_y + g["kt"] * np.sin(step.e_theta))
    return Command(v, w)


def _p_update(step, sent):
    a = step.gains["a"]
    return {"ex_filtered": a * step.state["ex_filtered"] + (1 - a) * step.e_x}


@pytest.fixture
def numeric_only():
    spec = register_controller(
        Controller(name="lin_test_p", config=_PConfig, law=_p_law, update=_p_update,
                   states=("ex_filtered",),
                   presentation=Presentation(label="filtered P (test)",
                                             style={"color": "tab:green"}))
    )  # fmt: skip
    yield spec
    unregister_controller(spec.name)


def test_controller_without_analytic_linearisation_is_linearised_by_control_linearize(
    paper, numeric_only
):
    """The numeric model of a filtered proportional law is its hand linearisation: D = [[0,0,0],
    [0, v_r k_y, v_r k_θ]], H = [[k_x], [0]], F = a, G = [1 − a, 0, 0]; the studies' ZOH model
    built from it matches the one sampled-loop map, and the stability check runs on it: the
    run's rho_max is that map's, and dt = 2.5 s (k_x dt > the filter loop's limit) is `unstable`."""
    t = 5.0
    lin = L.controller_model(paper, numeric_only, [t])
    v = make_reference(paper.reference, 60.0)(t).v
    np.testing.assert_allclose(lin.D[0], [[0, 0, 0], [0, 4.0 * v, 2.0 * v]], atol=1e-6)
    np.testing.assert_allclose(lin.H[0], [[1.0], [0.0]], atol=1e-6)
    np.testing.assert_allclose(lin.F[0], [[0.5]], atol=1e-6)
    np.testing.assert_allclose(lin.G[0], [[0.5, 0, 0]], atol=1e-6)
    dt = paper.simulation.dt
    rho_loop = S.spectral_radius(S.sampled_error_map(paper, numeric_only, round(t / dt)))
    assert abs(rho_loop - L.rho_along(paper, numeric_only, [t], dt)[0]) < 1e-4
    short = with_overrides(paper, {"simulation.duration": 5.0})
    st = S.sampled_stability(short, numeric_only)
    assert st.stable and 0.9 < st.worst[1] < 1.0
    # The run status of wmrctl.simulate uses the same check (engines/checks.py).
    result = wmrctl.simulate(short, numeric_only.name, engine="direct")
    assert result.checks["rho_max"] == pytest.approx(st.worst[1], abs=1e-12)
    unstable = wmrctl.simulate(
        with_overrides(short, {"simulation.dt": 2.5, "lin_test_p.kx": 1.0}),
        numeric_only.name,
        engine="direct",
    )
    assert unstable.status == "unstable" and "nominal loop" in unstable.message


def test_studies_run_for_a_controller_without_analytic_linearisation(paper, numeric_only):
    """Studies 3 and 4 run for a numeric-only controller and give it one row and a boundary: on
    a line its e_x filter loop z⁺ = a z + (1−a) e, e⁺ = e − dt k_x z has a finite dt*."""
    line = with_overrides(paper, {"reference": {"kind": "line"}, "simulation.duration": 10.0})
    names = [numeric_only.name]
    c = studies.closed_loop_study(line, quick=True, controllers=names)
    assert c.controllers[numeric_only.name].model == "control.linearize"
    assert c.controllers[numeric_only.name].max_real < 0
    s = studies.sampled_data_study(line, quick=True, engine="direct", controllers=names)
    assert np.isfinite(s.boundary[numeric_only.name])
    assert s.rho_at_dt[numeric_only.name] < 1.0
    assert s.loop_check_worst_small_dt < 1e-4
    text = summary_markdown(
        studies.Studies(
            scenario_name=line.name,
            plant=studies.plant_study(line, quick=True),
            error_dynamics=studies.error_dynamics_study(line, quick=True),
            closed_loop=c,
            sampled=s,
        )
    )
    assert numeric_only.label in text


def test_loop_map_boundary_has_the_closed_form_on_a_line(line):
    """dt* of the one sampled-loop map (the map of the `unstable` status) for backstepping on a
    line is min(2/k_x, 2 k_θ/(v k_y)): the line is time-invariant and RK4 integrates the
    linearised error dynamics (nilpotent A) exactly, so loop map and ZOH model coincide."""
    bs, v = line.backstepping, line.reference.speed
    expected = min(2.0 / bs.kx, 2.0 * bs.ktheta / (v * bs.ky))
    dt_star = stability_boundary(line, "backstepping", [20.0], 0.8 * expected, 1.25 * expected)
    assert dt_star == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("controller", ["backstepping", "fuzzy"])
def test_unstable_status_and_studies_boundary_come_from_one_map(line, controller):
    """The run check (sampled_stability) calls the loop unstable exactly beyond the studies'
    dt*: stable at 0.95·dt*, unstable at 1.05·dt* (same map, same operating point)."""
    zoh, _ = L.stability_boundary(line, controller, [0.0], np.geomspace(0.01, 10, 40))
    dt_star = studies._loop_boundary(line, controller, np.linspace(0, 60, 31), zoh)
    assert abs(dt_star / zoh - 1) < 1e-3  # a line: the frozen-time model is exact too
    for f, stable in ((0.95, True), (1.05, False)):
        sc = S.at_sample_time(with_overrides(line, {"simulation.duration": 20.0}), f * dt_star)
        assert S.sampled_stability(sc, controller).stable == stable


def test_perfect_tracking_of_a_circle_is_an_equilibrium_of_the_papers_pair(paper):
    """On a circle (constant v_r, w_r) the robot on the reference with the controller in its
    tracking state commands exactly (v_r, w_r): the paper's feed-forward memory sees no velocity
    error (odometry of an arc is exact), backstepping's feedback terms vanish. So the operating
    point is a true trajectory of the nominal sampled loop."""
    circle = with_overrides(paper, {"reference": {"kind": "circle"}})
    for c in ("fuzzy", "backstepping"):
        assert L.equilibrium_residual(circle, c, np.linspace(1.0, 50.0, 7)) < 1e-9


@pytest.mark.slow  # the quick suite's heaviest (issue 22: README command <= 5 min); CI runs -m slow
def test_study_figures_are_made_outside_pyplot_with_legends_off_the_data(paper):
    """Every figure of the four studies is made without pyplot (backend unchanged, no figure
    left in pyplot, its own Agg canvas) and no legend lies over an axes that draws data, with
    every registered controller in study 3 and three in study 4 (a free cell of the grid then
    holds the legend). Each controller's eigenvalues have their own colour and marker."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from tests.figure_checks import legends_clear_of_data, outside_pyplot

    line = with_overrides(paper, {"reference": {"kind": "line"}, "simulation.duration": 6.0})
    three = ["backstepping", "linear", "integral_backstepping"]
    figures = {}
    with outside_pyplot():
        for result in (
            studies.plant_study(line, quick=True),
            studies.error_dynamics_study(line, quick=True),
            studies.closed_loop_study(line, quick=True),
            studies.sampled_data_study(line, quick=True, engine="direct", controllers=three),
        ):
            figures |= study_outputs(result)[1]
    assert set(figures) == {"plant_jacobian.png", "error_dynamics.png",
                            "closed_loop_eigenvalues.png", "sampled_rho.png",
                            "sampled_confirmation.png"}  # fmt: skip
    for name, fig in figures.items():
        assert isinstance(fig.canvas, FigureCanvasAgg), name
        assert legends_clear_of_data(fig), name
    # One complex plane per controller (issue 18: six clouds on one plane hid each other).
    planes = figures["closed_loop_eigenvalues.png"].axes[: len(controller_names())]
    scatter = [c for ax in planes for c in ax.collections]
    assert len(scatter) == len(controller_names())
    styles = {(tuple(c.get_facecolor()[0][:3]), c.get_paths()[0].vertices.tobytes())
              for c in scatter}  # fmt: skip
    assert len(styles) == len(controller_names())
