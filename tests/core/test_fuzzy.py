"""Tests of wmrctl.fuzzy: rule tables, memberships, eq. (12) inference and the skfuzzy twin."""

import dataclasses
import math
import warnings

import numpy as np
import pytest
from skfuzzy import control as skctrl
from skfuzzy.membership import gaussmf

from wmrctl.core.fuzzy import (
    CENTRES,
    FLC,
    TABLE_I,
    TABLE_II,
    TERMS,
    skfuzzy_evaluate,
    to_skfuzzy,
)

TABLES = {"I": TABLE_I, "II": TABLE_II}
# A non-default but still symmetric parameter set, to test more than the defaults.
SIGMA7 = (0.2, 0.15, 0.1, 0.12, 0.1, 0.15, 0.2)
HEIGHT7 = (1.0, 0.8, 0.6, 1.0, 0.6, 0.8, 1.0)


@pytest.fixture(params=["I", "II"])
def flc(request):
    return FLC(TABLES[request.param])


@pytest.fixture(scope="module")
def twins():
    """Both FLCs with their skfuzzy twins (building one costs ~1 s, so once per module)."""
    flc1, flc2 = FLC(TABLE_I), FLC(TABLE_II)
    return [
        (flc1, to_skfuzzy(flc1)),
        (flc2, to_skfuzzy(flc2, inputs=("e_y", "e_theta"), output="w_fb")),
    ]


def neg(term):
    """The term mirrored about Z (NL <-> PL, ...)."""
    return TERMS[len(TERMS) - 1 - TERMS.index(term)]


def naive_eq12(table, x1, x2, sigma, height):
    """Eq. (12) written literally: sum over the 49 rules with skfuzzy's gaussmf."""
    sigma = np.broadcast_to(sigma, 7)
    height = np.broadcast_to(height, 7)
    x1, x2 = min(max(x1, -1.0), 1.0), min(max(x2, -1.0), 1.0)
    num = den = 0.0
    for i in range(7):
        for j in range(7):
            w = (height[i] * gaussmf(x1, CENTRES[i], sigma[i])) * (
                height[j] * gaussmf(x2, CENTRES[j], sigma[j])
            )
            num += CENTRES[TERMS.index(table[i][j])] * w
            den += w
    return num / den


# --- tables ---------------------------------------------------------------------------------


def test_terms_and_centres():
    """Seven terms NL..PL with centres equally spaced on [-1, 1]."""
    assert TERMS == ("NL", "N", "NS", "Z", "PS", "P", "PL")
    np.testing.assert_array_equal(CENTRES, np.linspace(-1, 1, 7))


@pytest.mark.parametrize("name", ["I", "II"])
def test_table_shape(name):
    """Each table is a 7x7 tuple of term-name tuples: 49 rules over the seven terms."""
    table = TABLES[name]
    assert isinstance(table, tuple) and all(isinstance(row, tuple) for row in table)
    assert len(table) == 7 and all(len(row) == 7 for row in table)
    assert {t for row in table for t in row} <= set(TERMS)


@pytest.mark.parametrize("name", ["I", "II"])
def test_table_odd_symmetric(name):
    """Entry (i, j) is the negation of entry (6-i, 6-j)."""
    table = TABLES[name]
    for i in range(7):
        for j in range(7):
            assert table[i][j] == neg(table[6 - i][6 - j]), (i, j)


@pytest.mark.parametrize("name", ["I", "II"])
def test_table_pinned_entries(name):
    """A few entries read off the printed tables (both print the same entries)."""
    table = TABLES[name]
    assert table[0] == ("PL", "PL", "PL", "P", "P", "PS", "Z")  # row NL
    assert table[3] == ("P", "P", "PS", "Z", "NS", "N", "N")  # row Z
    assert table[6] == ("Z", "NS", "N", "N", "NL", "NL", "NL")  # row PL
    assert [table[k][k] for k in range(7)] == ["PL", "PL", "P", "Z", "N", "NL", "NL"]
    assert table[1][6] == "NS" and table[2][1] == "P" and table[4][2] == "Z"
    assert table[5][0] == "PS" and table[6][0] == "Z" and table[0][6] == "Z"


@pytest.mark.parametrize("name", ["I", "II"])
def test_table_decreases_toward_lower_right(name):
    """The printed tables never increase along a row or down a column (no sign flip applied)."""
    idx = np.array([[TERMS.index(t) for t in row] for row in TABLES[name]])
    assert np.all(np.diff(idx, axis=0) <= 0) and np.all(np.diff(idx, axis=1) <= 0)
    assert idx[-1, -1] == 0  # (PL, PL) -> NL, exactly as printed


def test_output_matrix():
    """U holds the output singletons ū at the centres of the tabled output terms."""
    u = FLC(TABLE_I).U
    assert u.shape == (7, 7)
    assert u[0, 0] == 1.0 and u[6, 6] == -1.0 and u[3, 3] == 0.0
    assert u[0, 5] == pytest.approx(1 / 3) and u[6, 1] == pytest.approx(-1 / 3)
    with pytest.raises(ValueError):
        u[0, 0] = 0.5  # read-only: the dataclass is frozen


# --- memberships and eq. (12) ---------------------------------------------------------------


def test_membership_is_scaled_gaussmf():
    """membership() is a * gaussmf(x, x̄_k, σ_k) per term (eq. 13 with its exp)."""
    f = FLC(TABLE_I, sigma=SIGMA7, height=HEIGHT7)
    x = np.linspace(-1.3, 1.3, 27)
    mu = f.membership(x)
    assert mu.shape == (27, 7)
    for k in range(7):
        np.testing.assert_allclose(mu[:, k], HEIGHT7[k] * gaussmf(x, CENTRES[k], SIGMA7[k]))


def test_default_sets_cross_near_half():
    """With the default σ = 0.15, neighbouring sets cross at ~0.54 (near 0.5)."""
    mu = FLC(TABLE_I).membership(CENTRES[3] + 1 / 6)
    assert mu[3] == pytest.approx(mu[4]) and 0.45 < mu[3] < 0.6


@pytest.mark.parametrize(
    ("sigma", "height"), [(0.15, 1.0), (0.3, 0.5), (SIGMA7, HEIGHT7)], ids=["default", "s", "7"]
)
def test_evaluate_matches_literal_eq12(sigma, height):
    """The factorised evaluation equals the literal 49-rule sum of eq. (12)."""
    f = FLC(TABLE_II, sigma=sigma, height=height)
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1.2, 1.2, size=(25, 2))
    got = f.evaluate(pts[:, 0], pts[:, 1])
    want = [naive_eq12(TABLE_II, a, b, sigma, height) for a, b in pts]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)
    assert [f.evaluate(float(a), float(b)) for a, b in pts] == pytest.approx(want, abs=1e-13)


def test_scalar_and_array_paths_agree(flc):
    """The plain-Python scalar path and the numpy array path give the same numbers."""
    pts = np.random.default_rng(2).uniform(-1.5, 1.5, size=(200, 2))
    arr = flc.evaluate(pts[:, 0], pts[:, 1])
    sca = np.array([flc.evaluate(float(a), float(b)) for a, b in pts])
    np.testing.assert_allclose(sca, arr, rtol=0, atol=1e-14)


def test_zero_at_origin(flc):
    """f(0, 0) = 0 for both FLCs (scalar and array paths)."""
    assert abs(flc.evaluate(0.0, 0.0)) < 1e-12
    assert np.all(np.abs(flc.evaluate(np.zeros(3), np.zeros(3))) < 1e-12)


def test_odd_symmetry(flc):
    """f(-a, -b) = -f(a, b) on a grid (including points outside the universe)."""
    g = np.linspace(-1.4, 1.4, 57)
    a, b = np.meshgrid(g, g, indexing="ij")
    np.testing.assert_allclose(flc.evaluate(-a, -b), -flc.evaluate(a, b), rtol=0, atol=1e-14)
    f7 = FLC(flc.table, sigma=SIGMA7, height=HEIGHT7)
    np.testing.assert_allclose(f7.evaluate(-a, -b), -f7.evaluate(a, b), rtol=0, atol=1e-14)


def test_bounded_by_table_extremes(flc):
    """|f| <= 1 (the extreme output singletons) everywhere, approached at the corners."""
    g = np.linspace(-3.0, 3.0, 121)
    a, b = np.meshgrid(g, g)
    out = flc.evaluate(a, b)
    assert np.all(out <= flc.U.max()) and np.all(out >= flc.U.min())
    assert flc.evaluate(-1.0, -1.0) > 0.99 and flc.evaluate(1.0, 1.0) < -0.99


def test_monotonic_decrease_along_diagonal(flc):
    """f(t, t) strictly decreases on [-1, 1] (the tables decrease toward the lower right)."""
    t = np.linspace(-1.0, 1.0, 401)
    assert np.all(np.diff(flc.evaluate(t, t)) < 0)


def test_clipping(flc):
    """Inputs beyond ±1 (up to ±inf) give exactly the output at ±1 (bit-exact on one path:
    the clipped input is the same number); the array path agrees with the scalar one to
    rounding."""
    big = [1.0001, 2.0, 1e6, math.inf]
    for x in big:
        for other in (-0.7, 0.0, 0.4):
            # Same (scalar) path, same clipped input: must be bit-exact.
            assert flc.evaluate(x, other) == flc.evaluate(1.0, other)
            assert flc.evaluate(-x, other) == flc.evaluate(-1.0, other)
            assert flc.evaluate(other, x) == flc.evaluate(other, 1.0)
            assert flc.evaluate(other, -x) == flc.evaluate(other, -1.0)
    arr = np.array(big + [-v for v in big])
    want = np.where(arr > 0, flc.evaluate(1.0, 0.3), flc.evaluate(-1.0, 0.3))
    # Two code paths: arrays take NumPy's exp (SIMD loops), two scalars plain Python's
    # math.exp, which may differ in the last bit; 1e-14 absolute on outputs in [-1, 1].
    np.testing.assert_allclose(flc.evaluate(arr, 0.3), want, rtol=0, atol=1e-14)


@pytest.mark.parametrize(
    ("x1", "x2"),
    [
        (math.nan, 0.0),
        (0.0, math.nan),
        (np.float64("nan"), 0.0),
        (np.array(math.nan), 0.0),
        (np.array([0.0, math.nan]), 0.0),
        (0.0, [0.1, math.nan]),
    ],
)
def test_nan_raises(flc, x1, x2):
    """A NaN input raises ValueError (it has no clip and no meaningful output)."""
    with pytest.raises(ValueError, match="NaN"):
        flc.evaluate(x1, x2)


def test_broadcasting_shapes(flc):
    """Scalars give a float; (N,) gives (N,); inputs broadcast against each other."""
    assert type(flc.evaluate(0.2, -0.1)) is float
    assert type(flc.evaluate(1, 0)) is float
    assert type(flc.evaluate(np.float32(0.2), np.array(-0.1))) is float
    assert flc.evaluate(np.linspace(-1, 1, 9), np.zeros(9)).shape == (9,)
    assert flc.evaluate(np.zeros(9), 0.5).shape == (9,)
    assert flc.evaluate([0.1, 0.2], [0.3, 0.4]).shape == (2,)
    assert flc.evaluate(np.zeros((4, 1)), np.zeros(5)).shape == (4, 5)
    assert flc.evaluate(np.zeros((3, 2, 6)), np.zeros(6)).shape == (3, 2, 6)
    x = np.random.default_rng(3).uniform(-1, 1, (3, 4))
    assert flc.evaluate(x, x[:, :1]).shape == (3, 4)
    assert flc.evaluate(x, 0.1)[2, 1] == pytest.approx(flc.evaluate(x[2, 1], 0.1), abs=1e-15)


def test_firing(flc):
    """firing() is the normalised 7x7 rule strengths: sums to 1, Σ w U = f, peaks at the rule."""
    w = flc.firing(0.3, -0.55)
    assert w.shape == (7, 7) and np.all(w >= 0)
    assert w.sum() == pytest.approx(1.0)
    assert np.sum(w * flc.U) == pytest.approx(flc.evaluate(0.3, -0.55), abs=1e-14)
    assert np.unravel_index(np.argmax(flc.firing(CENTRES[5], CENTRES[1])), (7, 7)) == (5, 1)
    # Same path, same clipped input: must be bit-exact.
    np.testing.assert_array_equal(flc.firing(5.0, -5.0), flc.firing(1.0, -1.0))
    with pytest.raises(ValueError, match="NaN"):
        flc.firing(math.nan, 0.0)


def test_surface(flc):
    """surface() returns ij-indexed grids over [-1, 1]² and the matching outputs."""
    x1, x2, f = flc.surface(21)
    assert x1.shape == x2.shape == f.shape == (21, 21)
    assert x1[0, 0] == -1.0 and x1[-1, 0] == 1.0 and x2[0, -1] == 1.0  # rows x1, columns x2
    assert f[3, 17] == pytest.approx(flc.evaluate(x1[3, 17], x2[3, 17]), abs=1e-15)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"table": TABLE_I[:6]},
        {"table": (*TABLE_I[:6], ("PL",) * 6)},
        {"table": (*TABLE_I[:6], ("PM",) * 7)},
        {"table": TABLE_I, "sigma": 0.0},
        {"table": TABLE_I, "sigma": (0.1,) * 6},
        {"table": TABLE_I, "height": 0.0},
        {"table": TABLE_I, "height": 1.5},
        {"table": TABLE_I, "height": (1.0,) * 6 + (1.2,)},
    ],
)
def test_invalid_parameters(kwargs):
    """Malformed tables, σ <= 0 and heights outside (0, 1] raise ValueError."""
    with pytest.raises(ValueError):
        FLC(**kwargs)


def test_frozen_and_normalised_fields():
    """FLC is immutable; vector parameters are stored as tuples (so it compares by value)."""
    f = FLC(TABLE_I, sigma=np.array(SIGMA7), height=list(HEIGHT7))
    assert f.sigma == SIGMA7 and f.height == HEIGHT7
    assert f == FLC(TABLE_I, sigma=SIGMA7, height=HEIGHT7)
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.sigma = 0.3


# --- the skfuzzy.control twin ---------------------------------------------------------------

# Off the 1/600 grid of the twin on purpose, plus corners and clipped points.
TWIN_POINTS = [(0.0, 0.0), (0.123, -0.457), (-0.811, 0.294), (0.95, 0.61), (1.0, -1.0), (2.5, 0.07)]


def test_skfuzzy_twin_agrees(twins):
    """The skfuzzy.control twin (product AND, sum, narrow sets) matches evaluate() to 1e-4."""
    for flc, system in twins:
        for x1, x2 in TWIN_POINTS:
            assert skfuzzy_evaluate(system, x1, x2) == pytest.approx(
                flc.evaluate(x1, x2), abs=1e-4
            ), (flc.table is TABLE_I, x1, x2)


def test_skfuzzy_twin_structure(twins):
    """The twin has the 49 rules, the requested labels, product AND and additive accumulation."""
    (_, system1), (_, system2) = twins
    assert system2.wmrctl_io == (("e_y", "e_theta"), "w_fb")
    rules = list(system1.rules)
    assert len(rules) == 49 and all(r.and_func is np.multiply for r in rules)
    assert {a.label for a in system1.antecedents} == {"e_x", "int_e_x"}
    (cons,) = system1.consequents
    assert cons.label == "v_fb" and cons.accumulation_method is np.add
    assert cons.universe.min() < -1.0 and cons.universe.max() > 1.0


def test_skfuzzy_evaluate_repeatable(twins):
    """Repeated calls, and calls after a caching simulation, give the same output (no stale
    state accumulated through the shared Term objects)."""
    flc, system = twins[0]
    first = skfuzzy_evaluate(system, 0.31, -0.2)
    sim = skctrl.ControlSystemSimulation(system)  # caching: leaves state behind on the Terms
    sim.input["e_x"], sim.input["int_e_x"] = 0.31, -0.2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        sim.compute()
    assert skfuzzy_evaluate(system, 0.31, -0.2) == first
    assert first == pytest.approx(flc.evaluate(0.31, -0.2), abs=1e-4)


def test_skfuzzy_evaluate_clips_rejects_nan_and_filters_warning(twins):
    """skfuzzy_evaluate clips like evaluate, rejects NaN, and raises no warning even under
    'error' (the numpy DeprecationWarning of compute() is filtered inside)."""
    _, system = twins[1]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert skfuzzy_evaluate(system, -7.0, 0.4) == skfuzzy_evaluate(system, -1.0, 0.4)
    for bad in [(math.nan, 0.0), (0.0, np.float64("nan"))]:
        with pytest.raises(ValueError, match="NaN"):
            skfuzzy_evaluate(system, *bad)
    with pytest.raises(ValueError, match="scalar"):
        skfuzzy_evaluate(system, [0.0, 0.1], 0.0)
    with pytest.raises(ValueError, match="to_skfuzzy"):
        skfuzzy_evaluate(skctrl.ControlSystem(), 0.0, 0.0)


@pytest.mark.parametrize(
    "kwargs", [{"resolution": 1000}, {"inputs": ("a", "a")}, {"output": "e_x"}, {"weight": 0.0}]
)
def test_to_skfuzzy_rejects_bad_arguments(kwargs):
    """Resolutions whose grid misses the centres, clashing labels and bad weights raise."""
    with pytest.raises(ValueError):
        to_skfuzzy(FLC(TABLE_I), **kwargs)


def test_the_narrowest_allowed_sigma_is_finite_everywhere_and_narrower_is_refused():
    """At σ = MIN_SIGMA an input midway between two centres still has a membership above
    underflow, so eq. (12) is finite on the whole clipped universe (scalar and array paths);
    a narrower σ, where every membership of such an input underflows to 0 (0/0), is refused."""
    from wmrctl.core.fuzzy import MIN_SIGMA

    f = FLC(TABLE_I, sigma=MIN_SIGMA)
    x = np.linspace(-1.2, 1.2, 241)
    grid = f.evaluate(x[:, None], x[None, :])
    assert np.all(np.isfinite(grid))
    mid = 1.0 / 6.0  # midway between the centres 0 and 1/3
    assert math.isfinite(f.evaluate(mid, -mid))
    with pytest.raises(ValueError, match="sigma"):
        FLC(TABLE_I, sigma=MIN_SIGMA / 2)
