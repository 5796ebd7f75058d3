"""Property-based tests (hypothesis) of the toolkit's input handling and of its core functions.

Each property holds for *every* input of its domain, so hypothesis searches for a counterexample:
scenario parsing never crashes (any TOML loads or gives the one-line ScenarioError), the FLCs
stay within their table's extremes, are odd and finite and reject NaN, the posture error does not
see 2π turns, the metrics are homogeneous in the error, and the sampled plant step stays within
the RK4 error bound of the exact solution. Example counts are kept small so that the module runs
in a few seconds.
"""

import json
import math
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from wmrctl.controllers import fuzzy as law
from wmrctl.controllers.scenarios import SECTIONS, load_scenario, parse_scenario
from wmrctl.core.fuzzy import FLC, TABLE_I, TABLE_II
from wmrctl.core.metrics import COLUMNS, tracking_metrics
from wmrctl.core.plant import unicycle_rhs, unicycle_step
from wmrctl.core.posture import posture_error, wrap_angle
from wmrctl.scenario import (
    DISTURBANCE_KINDS,
    MAX_SAMPLES,
    REFERENCE_KINDS,
    Scenario,
    ScenarioError,
    with_overrides,
)

FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
FLCS = {"I": FLC(TABLE_I), "II": FLC(TABLE_II)}

# --------------------------------------------------------------------------------------------------
# Scenario parsing: any TOML loads or gives the one-line ScenarioError


def _toml(value) -> str:
    """A TOML literal for a Python value (strings via JSON, which TOML basic strings accept)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


def _all_keys():
    keys = {"kind", "name"}
    for spec in SECTIONS.values():
        for cls in spec.kinds.values() if spec.kinds else (spec.cls,):
            keys |= set(cls.__dataclass_fields__)
    return sorted(keys)


KEYS = _all_keys()
KINDS = sorted(REFERENCE_KINDS) + sorted(DISTURBANCE_KINDS) + ["spiral", ""]
SECTION_NAMES = [*SECTIONS, "bogus"]

scalars = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-320, 5e-324, 1e308, -1e308, 0.01, 60.0, 1.0, 3, 4]),
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(KINDS),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.sampled_from(KEYS), inner, max_size=3)
    ),
    max_leaves=12,
)
sections = st.dictionaries(
    st.sampled_from(SECTION_NAMES),
    st.dictionaries(st.sampled_from([*KEYS, "bogus"]), values, max_size=4),
    max_size=4,
)


def _document(top: dict) -> str:
    lines = []
    for name, table in top.items():
        lines.append(f"[{name}]")
        lines += [f"{json.dumps(k)} = {_toml(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _loads_or_one_line_error(text: str):
    """Parse ``text``: a Scenario, or a ScenarioError whose message is one non-empty line."""
    try:
        result = parse_scenario(text, source="hyp.toml")
    except ScenarioError as err:
        message = str(err)
        assert message.strip() and "\n" not in message and "\r" not in message
        assert message.startswith("hyp.toml:")
        return None
    assert isinstance(result, Scenario)
    return result


@FAST
@given(sections)
def test_structured_toml_loads_or_gives_one_line_error(top):
    """Tables of known and unknown sections and keys with hostile values never raise anything
    but the one-line ScenarioError; what loads has a valid sample grid."""
    scenario = _loads_or_one_line_error(_document(top))
    if scenario is not None:
        assert 1 <= scenario.n_samples and np.all(np.isfinite(scenario.times))


grid_numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.sampled_from([1e308, 1e-308, 5e-324, 1e300, 1e-300, 60.0, 0.01, 0.03]),
)


@FAST
@given(duration=grid_numbers, dt=grid_numbers, substeps=grid_numbers)
def test_any_time_grid_loads_or_gives_one_line_error(duration, dt, substeps):
    """Any [simulation] duration, dt and substeps (overflowing ratios, subnormal dt, huge
    integers) load to a grid of at most MAX_SAMPLES finite sample times or give the one-line
    error; none gives an OverflowError or a run of zero samples."""
    text = f"[simulation]\nduration = {_toml(duration)}\ndt = {_toml(dt)}\n"
    text += f"substeps = {_toml(substeps)}\n"
    scenario = _loads_or_one_line_error(text)
    if scenario is not None:
        assert 1 <= scenario.n_samples <= MAX_SAMPLES
        assert scenario.times[-1] == pytest.approx(scenario.simulation.duration, rel=1e-9)


@FAST
@given(st.text(alphabet=string.printable + "[]{}=\"'#.é\x00\x7f", max_size=200))
def test_arbitrary_text_loads_or_gives_one_line_error(text):
    """Any text, TOML or not, gives a Scenario or the one-line ScenarioError."""
    _loads_or_one_line_error(text)


@settings(max_examples=30, deadline=None)
@given(st.binary(max_size=64))
def test_arbitrary_bytes_in_a_file_give_one_line_error(tmp_path_factory, data):
    """A file of arbitrary bytes (not UTF-8, NUL, truncated) loads or gives the one-line error."""
    path = tmp_path_factory.mktemp("bytes") / "hyp.toml"
    path.write_bytes(data)
    try:
        load_scenario(path)
    except ScenarioError as err:
        assert "\n" not in str(err) and str(path) in str(err)


@FAST
@given(
    st.dictionaries(
        st.sampled_from(
            [
                "simulation.dt",
                "simulation.duration",
                "simulation.substeps",
                "simulation.initial_pose",
                "reference.kind",
                "reference.radius",
                "fuzzy.gamma",
                "fuzzy.input_scale",
                "robot.v_max",
                "disturbance.kind",
                "metrics.steady_fraction",
                "plant.uncertainty",
                "bogus.key",
                "reference",
            ]
        ),
        values,
        max_size=3,
    )  # fmt: skip
)
def test_overrides_give_a_scenario_or_one_line_error(overrides):
    """with_overrides validates like a file: a Scenario or a one-line ScenarioError only."""
    base = load_scenario()
    try:
        result = with_overrides(base, overrides)
    except ScenarioError as err:
        assert "\n" not in str(err)
    else:
        assert isinstance(result, Scenario)


# --------------------------------------------------------------------------------------------------
# FLCs: bounded by the table's extremes, odd, finite, NaN rejected

finite = st.floats(allow_nan=False, allow_infinity=False)
extended = st.floats(allow_nan=False, allow_infinity=True)


@FAST
@pytest.mark.parametrize("name", FLCS)
@given(x1=extended, x2=extended)
def test_flc_is_finite_bounded_and_odd(name, x1, x2):
    """For any input (±inf included) the output is finite, within [min U, max U] of the table's
    singletons, and odd: FLC(−a, −b) = −FLC(a, b); scalar and array paths agree."""
    flc = FLCS[name]
    f = flc.evaluate(x1, x2)
    assert math.isfinite(f)
    assert flc.U.min() - 1e-12 <= f <= flc.U.max() + 1e-12
    assert flc.evaluate(-x1, -x2) == pytest.approx(-f, abs=1e-12)
    arr = flc.evaluate(np.array([x1, -x1]), np.array([x2, -x2]))
    assert arr[0] == pytest.approx(f, abs=1e-12) and arr[1] == pytest.approx(-f, abs=1e-12)


@FAST
@pytest.mark.parametrize("name", FLCS)
@given(x=finite, which=st.sampled_from([0, 1]), array=st.booleans())
def test_flc_rejects_nan_clearly(name, x, which, array):
    """A NaN in either input raises ValueError saying NaN, on the scalar and the array path
    (skfuzzy would return a wrong number silently)."""
    args = [x, x]
    args[which] = float("nan")
    if array:
        args = [np.array([a, 0.0]) for a in args]
    with pytest.raises(ValueError, match="NaN"):
        FLCS[name].evaluate(*args)


@FAST
@given(
    e=st.tuples(finite, finite, st.floats(-10.0, 10.0)),
    int_ex=finite,
    kv=st.floats(0.0, 1e3),
    kw=st.floats(0.0, 1e3),
    scale=st.tuples(*[st.floats(1e-6, 1e6)] * 4),
)
def test_fuzzy_feedback_never_exceeds_its_output_gains(e, int_ex, kv, kw, scale):
    """Eqs. (10)-(11): |v_fb| <= k_v and |w_fb| <= k_w for any finite error, whatever the scales
    (an error of 1e308 m normalised by 0.5 m overflows to inf, which the FLC clips to its edge)."""
    with np.errstate(over="ignore"):
        v_fb, w_fb = law.fuzzy_feedback(
            np.array(e), int_ex, FLCS["I"], FLCS["II"], kv, kw, np.array(scale)
        )
    assert math.isfinite(v_fb) and math.isfinite(w_fb)
    assert abs(v_fb) <= kv * (1 + 1e-12) and abs(w_fb) <= kw * (1 + 1e-12)


# --------------------------------------------------------------------------------------------------
# Posture error: invariant to 2π turns of either heading

coord = st.floats(-1e3, 1e3)
angle = st.floats(-50.0, 50.0)


@FAST
@given(
    ref=st.tuples(coord, coord, angle),
    q=st.tuples(coord, coord, angle),
    k_ref=st.integers(-20, 20),
    k=st.integers(-20, 20),
)
def test_posture_error_is_invariant_to_full_turns(ref, q, k_ref, k):
    """Adding 2π·k to θ or to θ_ref changes neither e_x, e_y nor e_θ (up to rounding), and
    e_θ always lies in (−π, π]."""
    e = posture_error(ref, q)
    ref2 = (ref[0], ref[1], ref[2] + 2 * np.pi * k_ref)
    q2 = (q[0], q[1], q[2] + 2 * np.pi * k)
    e2 = posture_error(ref2, q2)
    scale = 1.0 + np.hypot(ref[0] - q[0], ref[1] - q[1])
    # cos(θ + 2πk) differs from cos θ by the rounding of θ + 2πk: ~|θ + 2πk|·1e-16.
    tol = 1e-12 * scale * (1 + abs(q[2]) + 2 * np.pi * abs(k))
    assert abs(e2[0] - e[0]) <= tol and abs(e2[1] - e[1]) <= tol
    assert abs(wrap_angle(e2[2] - e[2])) <= 1e-12 * (1 + abs(ref[2]) + abs(q[2]) + 300)
    assert -np.pi < e[2] <= np.pi and -np.pi < e2[2] <= np.pi


# --------------------------------------------------------------------------------------------------
# Metrics: zero for zero error, homogeneous in the error


def _signals(rng, n, scale=1.0):
    return {
        name: scale * rng.standard_normal(n)
        for name in ("e_x", "e_y", "e_theta", "err_x", "err_y", "v", "w")
    }


@FAST
@given(n=st.integers(3, 200), dt=st.floats(1e-3, 1.0), band=st.floats(1e-3, 1.0))
def test_metrics_of_zero_error_are_zero(n, dt, band):
    """With zero error and zero command, every metric is 0 (settling at once, t = 0)."""
    t = np.arange(n) * dt
    zero = {name: np.zeros(n) for name in ("e_x", "e_y", "e_theta", "err_x", "err_y", "v", "w")}
    m = tracking_metrics(zero, t, band=band)
    assert set(m) == set(COLUMNS)
    assert all(float(v) == 0.0 for v in m.values())


@FAST
@given(
    n=st.integers(3, 200),
    dt=st.floats(1e-3, 1.0),
    c=st.floats(1e-3, 1e3),
    seed=st.integers(0, 2**32 - 1),
    band=st.floats(1e-2, 2.0),
)
def test_metrics_scale_with_the_error(n, dt, c, seed, band):
    """Scaling every error and command by c > 0 scales IAE, ITAE, RMS, max by c, ISE and the
    efforts by c², and leaves the settling time unchanged when the band is scaled too."""
    t = np.arange(n) * dt
    s = _signals(np.random.default_rng(seed), n)
    m1 = tracking_metrics(s, t, band=band, band_theta=band)
    mc = tracking_metrics({k: c * v for k, v in s.items()}, t, band=c * band, band_theta=c * band)
    for col in COLUMNS:
        power = 2 if col.startswith(("ise_", "effort_")) else (0 if "settle" in col else 1)
        expected = c**power * m1[col]
        if np.isinf(m1[col]):
            assert np.isinf(mc[col])
        else:
            assert mc[col] == pytest.approx(expected, rel=1e-9, abs=1e-300), col


# --------------------------------------------------------------------------------------------------
# Plant: the sampled step against solve_ivp


@settings(max_examples=40, deadline=None)
@given(
    q=st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-10, 10)),
    v=st.floats(-2.0, 2.0),
    w=st.floats(-10.0, 10.0),
    delta=st.floats(-0.5, 0.5),
    dt=st.floats(1e-3, 0.2),
    substeps=st.integers(1, 8),
    amp=st.floats(0.0, 0.1),
)
def test_plant_step_error_per_sample_is_within_the_rk4_bound(q, v, w, delta, dt, substeps, amp):
    """One ZOH sample of eq. (1) by RK4 matches DOP853 (rtol 1e-11) to within the RK4 local error
    bound |v|·h·(|w| h)⁴/60 per substep (h = dt/substeps) plus the disturbance's share."""
    u = np.array([v, w])

    def dist(t):
        t = np.asarray(t, dtype=float)
        return amp * np.stack([np.sin(3 * t), np.cos(2 * t), np.sin(t)], axis=-1)

    t0 = 0.3
    step = unicycle_step(t0, np.array(q), u, dt, delta, dist, substeps)
    sol = solve_ivp(
        lambda t, x: unicycle_rhs(x, u, delta, dist(t)),
        (t0, t0 + dt), np.array(q), method="DOP853", rtol=1e-11, atol=1e-13,
    )  # fmt: skip
    h = dt / substeps
    g = 1 + delta
    bound = substeps * (abs(g * v) * h * (abs(g * w) * h) ** 4 / 60 + amp * 10 * h**5) + 1e-11
    err = np.abs(step - sol.y[:, -1]).max()
    assert err <= bound, (err, bound)


def test_plant_step_error_on_the_papers_grid_is_negligible():
    """At the paper's dt = 0.01 s with 4 substeps and |w| up to 10 rad/s the per-sample error is
    below 1e-10 m (RK4 bound ~6e-11 m at |w| = 10): integration does not limit the results."""
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(-5, 5, 3)
        u = np.array([rng.uniform(-1, 1), rng.uniform(-10, 10)])
        step = unicycle_step(0.0, q, u, 0.01, 0.1, None, 4)
        sol = solve_ivp(
            lambda t, x, u=u: unicycle_rhs(x, u, 0.1), (0.0, 0.01), q,
            method="DOP853", rtol=1e-12, atol=1e-14,
        )  # fmt: skip
        worst = max(worst, np.abs(step - sol.y[:, -1]).max())
    assert worst < 1e-10


@settings(max_examples=20, deadline=None)
@given(theta=st.floats(-1e3, 1e3), k=st.integers(-100, 100))
def test_plant_step_does_not_see_full_turns(theta, k):
    """The plant's motion depends on θ only through sin and cos: θ + 2πk moves the robot the same
    way (the heading itself is carried along, unwrapped)."""
    assume(abs(theta + 2 * np.pi * k) < 1e3)
    u = np.array([0.5, 1.0])
    a = unicycle_step(0.0, np.array([0.0, 0.0, theta]), u, 0.01)
    b = unicycle_step(0.0, np.array([0.0, 0.0, theta + 2 * np.pi * k]), u, 0.01)
    assert np.allclose(a[:2], b[:2], atol=1e-12)
    assert b[2] - a[2] == pytest.approx(2 * np.pi * k, abs=1e-9)
