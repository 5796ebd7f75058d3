"""Tests of wmrctl.scenario: reading, validating, writing and overriding scenario files."""

import dataclasses
import importlib.resources
import math
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmrctl import scenario as sc
from wmrctl.controllers.scenarios import SECTIONS, load_scenario, parse_scenario, scenario_from_dict
from wmrctl.scenario import (
    DISTURBANCE_KINDS,
    REFERENCE_KINDS,
    CircleConfig,
    LemniscateConfig,
    NoiseConfig,
    Scenario,
    ScenarioError,
    Simulation,
    SinusoidConfig,
    WaypointsConfig,
    scenario_to_toml,
    with_overrides,
)


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario()


# --------------------------------------------------------------------------------------------------
# Built-in scenario


def test_builtin_loads_with_every_section(paper):
    """The built-in paper scenario loads, and every registered section is present and typed."""
    assert paper.name == "paper-lemniscate"
    for name, spec in SECTIONS.items():
        value = getattr(paper, name)
        allowed = tuple(spec.kinds.values()) if spec.kinds else (spec.cls,)
        assert isinstance(value, allowed), name
    from wmrctl.registry import controllers

    own = {"simulation", "reference", "plant", "disturbance", "robot", "metrics", "mujoco"}
    own |= {"sensor", "actuator", "montecarlo"}
    assert set(SECTIONS) == own | {c.section for c in controllers()}
    # The controllers' sections sit where the paper's gains always were, in registry order.
    names = list(SECTIONS)
    first = names.index("disturbance") + 1
    assert names[first : first + len(controllers())] == [c.section for c in controllers()]


def test_builtin_values(paper):
    """The built-in file holds the values of the brief (lemniscate, sinusoid, no saturation)."""
    assert paper.simulation == Simulation(duration=60.0, dt=0.01)
    assert paper.reference == LemniscateConfig(center=(0.5, 0.5), amplitude=(1.5, 1.0), period=30.0)
    assert paper.disturbance == SinusoidConfig(
        amplitude=(0.02, 0.02, 0.05), frequency=(0.1, 0.1, 0.2), phase=(0.0, math.pi / 2, 0.0)
    )
    assert paper.plant.uncertainty == 0.1
    assert (paper.backstepping.kx, paper.backstepping.ky, paper.backstepping.ktheta) == (1, 10, 3)
    assert paper.robot.v_max is None and paper.robot.w_max is None


def test_builtin_file_comments_every_key():
    """Every key line of the built-in paper.toml carries a comment (unit / meaning)."""
    text = (importlib.resources.files("wmrctl") / "data" / "paper.toml").read_text("utf-8")
    assert text.startswith("#")  # header comment
    for line in text.splitlines():
        if "=" in line and not line.lstrip().startswith("#"):
            assert "#" in line.split("=", 1)[1], line


def test_time_grid(paper):
    """n_samples = duration / dt, and times are N + 1 exact multiples of dt."""
    assert paper.n_samples == 6000
    t = paper.times
    assert t.shape == (6001,)
    np.testing.assert_array_equal(t, np.arange(6001) * 0.01)
    assert t[0] == 0.0 and math.isclose(t[-1], 60.0)


def test_scenario_is_immutable(paper):
    """Scenarios and their sections are frozen."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.simulation.dt = 0.02  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        paper.name = "x"  # type: ignore[misc]


# --------------------------------------------------------------------------------------------------
# Round trip


def test_round_trip_builtin(paper):
    """parse_scenario(scenario_to_toml(s)) == s for the built-in scenario."""
    assert parse_scenario(scenario_to_toml(paper)) == paper


def _every_kind_scenarios():
    for kind in REFERENCE_KINDS:
        for dkind in DISTURBANCE_KINDS:
            yield (
                f"{kind}-{dkind}",
                {
                    "name": f"a 'quoted' \"name\" \\ é # [{kind}]",
                    "reference": {"kind": kind},
                    "disturbance": {"kind": dkind},
                    "robot": {"v_max": 0.7},
                },
            )


@pytest.mark.parametrize(("label", "data"), list(_every_kind_scenarios()))
def test_round_trip_every_kind(label, data):
    """The round trip is exact for every reference and disturbance kind and an awkward name."""
    s = scenario_from_dict(data, label)
    text = scenario_to_toml(s)
    assert parse_scenario(text) == s
    assert "v_max = 0.7" in text and "w_max" in text  # None is left out, but mentioned


def test_emitter_writes_every_key_with_comment(paper):
    """The emitted TOML fills in every non-None key, each with a comment."""
    data = tomllib.loads(scenario_to_toml(paper))
    for name, table in sc.scenario_to_dict(paper).items():
        if isinstance(table, dict):
            assert set(data[name]) == set(table), name
    for line in scenario_to_toml(paper).splitlines()[1:]:
        if "=" in line and not line.startswith("#"):
            assert "  # " in line, line


def test_every_field_documented():
    """Every key of every section has a description, so the emitter can comment it."""
    classes = {spec.cls for spec in SECTIONS.values()}
    classes |= set(REFERENCE_KINDS.values()) | set(DISTURBANCE_KINDS.values())
    for cls in classes:
        for f in dataclasses.fields(cls):
            assert f.metadata.get("doc"), f"{cls.__name__}.{f.name}"


_finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=60, deadline=None)
@given(
    # [fuzzy] kv >= 0 (a physical sign): the float's magnitude; -0.0 (>= 0) keeps its sign.
    kv=_finite.map(lambda x: x if x >= 0 else -x),
    unc=st.floats(min_value=-0.999999, max_value=1e12, allow_nan=False),
    center=st.tuples(_finite, _finite),
    points=st.lists(st.tuples(_finite, _finite), min_size=3, max_size=8, unique=True),
)
def test_round_trip_arbitrary_floats(paper, kv, unc, center, points):
    """Any finite float, however awkward (subnormal, 1e300, -0.0), survives the round trip."""
    s = with_overrides(
        paper,
        {
            "fuzzy.kv": kv,
            "plant.uncertainty": unc,
            "reference.kind": "waypoints",
            "reference.points": points,
        },
    )
    s2 = with_overrides(paper, {"reference.center": center})
    for x in (s, s2):
        back = parse_scenario(scenario_to_toml(x))
        assert back == x
        # == treats -0.0 as 0.0; the sign must survive too.
        assert math.copysign(1, back.fuzzy.kv) == math.copysign(1, x.fuzzy.kv)


# --------------------------------------------------------------------------------------------------
# Defaults


def test_sparse_file_fills_defaults(paper):
    """A sparse file takes every omitted key and section from the defaults."""
    s = parse_scenario('name = "sparse"\n[plant]\nuncertainty = 0.3\n', "sparse.toml")
    assert s.plant.uncertainty == 0.3 and s.plant.model == "kinematic"
    assert s.simulation == Simulation()
    assert s.disturbance == sc.NoDisturbanceConfig()  # omitted kind in [disturbance] is "none"
    # Keys without a natural default take the built-in scenario's values.
    assert s.reference == paper.reference
    assert s.backstepping == paper.backstepping
    assert s.fuzzy == paper.fuzzy
    assert s.metrics == paper.metrics


def test_omitted_kind_defaults():
    """[reference] without kind is a lemniscate; [disturbance] without kind is 'none'."""
    s = parse_scenario("[reference]\nperiod = 40\n[disturbance]\n")
    assert s.reference == LemniscateConfig(period=40.0)
    assert s.disturbance.kind == "none"


def test_empty_file_name_from_source():
    """An empty file is valid; the name defaults to the file's stem."""
    assert parse_scenario("", "runs/fast.toml").name == "fast"
    assert parse_scenario("").name == "unnamed"


def test_kind_defaults():
    """A kind given alone takes that kind's defaults."""
    s = parse_scenario('[reference]\nkind = "circle"\n[disturbance]\nkind = "noise"\nseed = 7')
    assert s.reference == CircleConfig()
    assert s.disturbance == NoiseConfig(seed=7)


# --------------------------------------------------------------------------------------------------
# Errors

BAD = [
    ("[simulation]\ndt = -0.01", "x.toml: [simulation] dt: must be > 0, got -0.01"),
    ("[simulation]\ndt = 0", "[simulation] dt: must be > 0"),
    ("[foo]\na = 1", "x.toml: unknown section [foo] (expected one of: simulation, reference"),
    ("foo = 1", "foo: unknown top-level key"),
    (
        '[reference]\nkind = "spiral"',
        "x.toml: [reference] kind: unknown kind 'spiral' "
        "(expected one of: circle, lemniscate, line, waypoints)",
    ),
    (
        "[reference]\nradius = 1.0",
        "x.toml: [reference] radius: not a key of kind 'lemniscate' (keys: kind, center,",
    ),
    ('[disturbance]\nkind = "wind"', "[disturbance] kind: unknown kind 'wind'"),
    ("[disturbance]\nradius = 1", "[disturbance] radius: not a key of kind 'none'"),
    ("[simulation]\nfoo = 1", "[simulation] foo: unknown key (keys: duration, dt,"),
    (
        "[simulation]\nduration = 60.005",
        "x.toml: [simulation] duration: 60.005 s is not a whole number of samples of dt = 0.01 s",
    ),
    ("[simulation]\nduration = 0", "[simulation] duration: must be > 0"),
    ("[simulation]\nduration = -5", "[simulation] duration: must be > 0"),
    ("[simulation]\ndt = nan", "[simulation] dt: must be a finite number, got nan"),
    ("[simulation]\ndt = inf", "[simulation] dt: must be a finite number, got inf"),
    ("[reference]\nperiod = -inf", "[reference] period: must be a finite number"),
    ('[simulation]\ndt = "0.01"', "[simulation] dt: expected a number, got string"),
    ("[simulation]\ndt = true", "[simulation] dt: expected a number, got boolean"),
    ("[simulation]\nsubsteps = 4.0", "[simulation] substeps: expected an integer"),
    ("[simulation]\nsubsteps = 0", "[simulation] substeps: must be >= 1"),
    ("[simulation]\ninitial_pose = [0, 0]", "[simulation] initial_pose: expected an array of 3"),
    ("[simulation]\ninitial_pose = [0, 0, 0, 0]", "[simulation] initial_pose: expected an array"),
    ("[simulation]\ninitial_pose = 0", "[simulation] initial_pose: expected an array"),
    ("[simulation]\ninitial_pose = [0, 0, true]", "[simulation] initial_pose: element 2"),
    ("[simulation]\ninitial_pose = [0, 0, nan]", "[simulation] initial_pose: element 2"),
    ("simulation = 3", "simulation: expected a table [simulation]"),
    ('name = ""', "name: must be a non-empty string"),
    ('name = "  "', "name: must be a non-empty string"),
    ("name = 3", "name: must be a non-empty string"),
    ("[reference]\namplitude = [1.5, 0]", "[reference] amplitude: every element must be > 0"),
    ("[reference]\nperiod = 0", "[reference] period: must be > 0"),
    ("[reference]\nkind = 3", "[reference] kind: expected a string"),
    ('[reference]\nkind = "circle"\nradius = -1', "[reference] radius: must be > 0"),
    ('[reference]\nkind = "circle"\nclockwise = 1', "[reference] clockwise: expected true"),
    ('[reference]\nkind = "line"\nspeed = 0', "[reference] speed: must be > 0"),
    (
        '[reference]\nkind = "waypoints"\npoints = [[0, 0], [1, 1]]',
        "[reference] points: needs at least 3 points",
    ),
    (
        '[reference]\nkind = "waypoints"\npoints = [[0, 0], [1, 1], [1, 1]]',
        "[reference] points: points 1 and 2 are equal",
    ),
    (
        '[reference]\nkind = "waypoints"\npoints = [[0, 0], [1, 1], [2, 1, 0]]',
        "[reference] points: element 2: expected an array of 2",
    ),
    ('[plant]\nmodel = "dynamic"', "[plant] model: must be one of: kinematic"),
    ("[plant]\nuncertainty = -1", "[plant] uncertainty: must be > -1"),
    ("[plant]\nuncertainty = inf", "[plant] uncertainty: must be a finite number"),
    (
        '[disturbance]\nkind = "sinusoid"\nfrequency = [0, -1, 0]',
        "[disturbance] frequency: every element must be >= 0",
    ),
    ('[disturbance]\nkind = "sinusoid"\nphase = [0, 0]', "[disturbance] phase: expected an array"),
    ('[disturbance]\nkind = "step"\nstart_time = -1', "[disturbance] start_time: must be >= 0"),
    ('[disturbance]\nkind = "noise"\nbandwidth = 0', "[disturbance] bandwidth: must be > 0"),
    ('[disturbance]\nkind = "noise"\ncomponents = 0', "[disturbance] components: must be >= 1"),
    ('[disturbance]\nkind = "noise"\nseed = 1.5', "[disturbance] seed: expected an integer"),
    (
        '[disturbance]\nkind = "noise"\namplitude = [0, -0.1, 0]',
        "[disturbance] amplitude: every element must be >= 0",
    ),
    ("[backstepping]\nky = -1", "[backstepping] ky: must be >= 0"),
    ('[backstepping]\nkx = "1"', "[backstepping] kx: expected a number"),
    ('[fuzzy]\nvelocity_error = "delayed"', "[fuzzy] velocity_error: must be one of: measured"),
    ("[fuzzy]\ninput_scale = [1, 1, 0, 1]", "[fuzzy] input_scale: every element must be > 0"),
    ("[fuzzy]\ninput_scale = [1, 1, 1]", "[fuzzy] input_scale: expected an array of 4"),
    ("[fuzzy]\ngamma = [0.5]", "[fuzzy] gamma: expected an array of 2"),
    ("[fuzzy]\nsigma = 0.005", "[fuzzy] sigma: must be >= 0.01"),
    ("[fuzzy]\nintegral_limit = -1", "[fuzzy] integral_limit: must be > 0"),
    ("[fuzzy]\nkv = false", "[fuzzy] kv: expected a number, got boolean"),
    ("[robot]\nv_max = 0", "[robot] v_max: must be > 0"),
    ("[robot]\nw_max = -2", "[robot] w_max: must be > 0"),
    ("[metrics]\nband = 0", "[metrics] band: must be > 0"),
    ("[metrics]\nsteady_fraction = 1.0", "[metrics] steady_fraction: must be in (0, 1)"),
    ("[metrics]\nsteady_fraction = 0", "[metrics] steady_fraction: must be in (0, 1)"),
    ("[simulation.extra]\na = 1", "[simulation] extra: unknown key"),
    ("[simulation\n", "x.toml: invalid TOML: "),
    ("dt = = 1", "x.toml: invalid TOML: "),
    ('name = "a\nb"', "x.toml: invalid TOML: "),
]


@pytest.mark.parametrize(("text", "expected"), BAD, ids=[e for _, e in BAD])
def test_bad_input_raises_one_line_error(text, expected):
    """Each bad input raises ScenarioError, a ValueError, on one line naming the file and key."""
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "x.toml")
    message = str(info.value)
    assert "\n" not in message and "\r" not in message
    assert message.startswith("x.toml: ")
    assert expected in message
    assert isinstance(info.value, ValueError)


def test_missing_file(tmp_path):
    """A missing file gives 'cannot read file' and names the file."""
    path = tmp_path / "x.toml"
    with pytest.raises(ScenarioError, match=r"x\.toml: cannot read file: No such file") as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: cannot read file: No such file or directory"


def test_load_file_and_bad_encoding(tmp_path, paper):
    """load_scenario reads a file written by scenario_to_toml; non-UTF-8 bytes are an error."""
    good = tmp_path / "good.toml"
    good.write_text(scenario_to_toml(paper), encoding="utf-8")
    assert load_scenario(good) == paper
    assert load_scenario(str(good)) == paper
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'name = "\xff"\n')
    with pytest.raises(ScenarioError, match="bad.toml: invalid TOML"):
        load_scenario(bad)


def test_error_attributes():
    """ScenarioError exposes source, section, key and problem separately."""
    with pytest.raises(ScenarioError) as info:
        parse_scenario("[simulation]\ndt = -0.01", "paper.toml")
    err = info.value
    assert (err.source, err.section, err.key) == ("paper.toml", "simulation", "dt")
    assert err.problem == "must be > 0, got -0.01"


def test_direct_construction_validates():
    """Building a section in Python validates (and converts) as reading a file does."""
    with pytest.raises(ScenarioError, match=r"^Simulation\.dt: must be > 0"):
        Simulation(dt=-1.0)
    with pytest.raises(ScenarioError, match="duration"):
        dataclasses.replace(Simulation(), duration=1.005)
    assert Simulation(initial_pose=[1, 2, 3]).initial_pose == (1.0, 2.0, 3.0)  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="must be 'circle'"):
        CircleConfig(kind="line")  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="reference"):
        Scenario(name="x", reference=SinusoidConfig())  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------------
# Types


def test_int_accepted_for_float():
    """An integer where a float is expected is accepted and stored as float."""
    s = parse_scenario("[simulation]\nduration = 60\ndt = 1\n[fuzzy]\ngamma = [1, 0]")
    assert s.simulation.duration == 60.0 and type(s.simulation.duration) is float
    assert s.simulation.dt == 1.0 and type(s.simulation.dt) is float
    assert all(type(g) is float for g in s.fuzzy.gamma)
    assert s.n_samples == 60


@pytest.mark.parametrize("value", ["true", "false", "[true, 0, 0]"])
def test_bool_rejected_for_number(value):
    """A TOML boolean is never a number (although Python's bool is an int)."""
    key = "initial_pose" if value.startswith("[") else "duration"
    with pytest.raises(ScenarioError, match=f"{key}: .*expected a number, got boolean"):
        parse_scenario(f"[simulation]\n{key} = {value}")
    with pytest.raises(ScenarioError, match="expected an integer, got boolean"):
        parse_scenario("[simulation]\nsubsteps = true")


def test_duration_tolerance():
    """60.0 / 0.01 is not exactly 6000 in binary; the whole-sample check tolerates that."""
    s = parse_scenario("[simulation]\nduration = 0.3\ndt = 0.1")
    assert s.n_samples == 3
    assert len(s.times) == 4


# --------------------------------------------------------------------------------------------------
# Overrides


def test_with_overrides_changes_keys(paper):
    """with_overrides changes the given keys only and returns a new scenario."""
    s = with_overrides(paper, {"fuzzy.kv": 2.0, "plant.uncertainty": 0, "name": "tuned"})
    assert s.fuzzy.kv == 2.0 and s.plant.uncertainty == 0.0 and s.name == "tuned"
    assert s.fuzzy.kw == paper.fuzzy.kw and s.reference == paper.reference
    assert paper.fuzzy.kv == 1.0  # the original is untouched


def test_with_overrides_validates(paper):
    """Overrides go through the same validation: dt = -1 raises."""
    with pytest.raises(ScenarioError, match=r"\[simulation\] dt: must be > 0, got -1"):
        with_overrides(paper, {"simulation.dt": -1})
    with pytest.raises(ScenarioError, match="duration"):
        with_overrides(paper, {"simulation.dt": 0.007})
    with pytest.raises(ScenarioError, match=r"\[fuzzy\] kvv: unknown key"):
        with_overrides(paper, {"fuzzy.kvv": 1.0})
    with pytest.raises(ScenarioError, match="override key"):
        with_overrides(paper, {"nosuch.kv": 1.0})
    with pytest.raises(ScenarioError, match="expected a number, got boolean"):
        with_overrides(paper, {"fuzzy.kv": True})


def test_with_overrides_kind_and_sections(paper):
    """Changing a kind starts from that kind's defaults; None removes a key; numpy is accepted."""
    s = with_overrides(paper, {"reference.kind": "circle", "reference.radius": 2})
    assert s.reference == CircleConfig(radius=2.0)
    s = with_overrides(paper, {"disturbance": {"kind": "step", "start_time": 5}})
    assert s.disturbance == sc.StepConfig(start_time=5.0)
    s = with_overrides(paper, {"robot.v_max": 0.5})
    assert with_overrides(s, {"robot.v_max": None}).robot.v_max is None
    s = with_overrides(
        paper,
        {"fuzzy.kv": np.float64(1.5), "disturbance.kind": "noise", "disturbance.seed": np.int64(3)},
    )
    assert s.fuzzy.kv == 1.5 and type(s.fuzzy.kv) is float
    assert s.disturbance == NoiseConfig(seed=3) and type(s.disturbance.seed) is int
    s = with_overrides(
        paper,
        {"reference.kind": "waypoints", "reference.points": np.array([[0, 0], [1, 0], [1, 1]])},
    )
    assert s.reference == WaypointsConfig(points=((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)))
    assert parse_scenario(scenario_to_toml(s)) == s


def _full_rebuild(scenario, overrides):
    """with_overrides' definition: the scenario as a dict, the keys set, every section rebuilt."""
    from wmrctl.scenario.io import scenario_to_dict

    data = scenario_to_dict(scenario)
    for dotted, value in sorted(overrides.items(), key=lambda kv: not kv[0].endswith(".kind")):
        name, k = dotted.split(".")
        if k == "kind" and data[name].get("kind") != value:
            data[name] = {}
        if value is None:
            data[name].pop(k, None)
        else:
            data[name][k] = value
    return scenario_from_dict(data, "<overrides>")


@pytest.mark.parametrize(
    "overrides",
    [
        {"plant.uncertainty": -0.25, "disturbance.amplitude": [0.01, 0.0, 0.2]},
        {"simulation.initial_pose": [0.1, -0.2, 0.3], "fuzzy.kv": 2.5, "backstepping.kx": 0.5},
        {"disturbance.kind": "step", "disturbance.start_time": 3.0},
        {"disturbance.kind": "sinusoid", "disturbance.phase": None},
        {"sensor.kind": "noise", "sensor.seed": 7, "robot.v_max": 0.4},
        {"simulation.dt": 0.02, "mujoco.floor_friction": 0.3},
    ],
)
def test_section_key_overrides_equal_a_full_rebuild(paper, overrides):
    """Overrides of <section>.<key> rebuild only the sections they touch (a batch validates
    every run's scenario so); the result is exactly the scenario that rebuilding every section
    from the dict gives."""
    assert with_overrides(paper, overrides) == _full_rebuild(paper, overrides)


@pytest.mark.parametrize(
    "overrides, words",
    [
        ({"plant.uncertainty": -1.5}, "[plant] uncertainty"),
        ({"disturbance.nope": 1.0}, "[disturbance] nope"),
        ({"simulation.dt": 0.007}, "[simulation]"),
    ],
)
def test_section_key_overrides_refuse_as_a_full_rebuild_does(paper, overrides, words):
    """A bad value through the partial rebuild is the same one-line error, naming the key and
    the source, as through a full rebuild."""
    with pytest.raises(ScenarioError) as fast:
        with_overrides(paper, overrides)
    with pytest.raises(ScenarioError) as full:
        _full_rebuild(paper, overrides)
    assert str(fast.value) == str(full.value)
    assert words in str(fast.value) and "\n" not in str(fast.value)


# --------------------------------------------------------------------------------------------------
# The scenario is given its controllers' sections


def test_a_scenario_has_the_controllers_it_is_given():
    """The scenario layer's readers take the controllers' sections as an argument and read no
    registry: with ``{"fuzzy": FuzzyConfig}`` a scenario has the [fuzzy] section only, though
    every built-in is registered; another controller's section is unknown in a file and in an
    override, and the scenario round-trips and overrides with what it was given."""
    from wmrctl.controllers.fuzzy import FuzzyConfig
    from wmrctl.scenario import io

    given = {"fuzzy": FuzzyConfig}
    s = io.parse_scenario('name = "x"\n[fuzzy]\nkv = 0.5\n', controllers=given)
    assert s.fuzzy.kv == 0.5 and list(s.gains) == ["fuzzy"]
    assert [n for n in s.sections if n not in sc.STATIC_SECTIONS] == ["fuzzy"]
    with pytest.raises(AttributeError):
        s.backstepping  # noqa: B018  (registered, but not given)
    with pytest.raises(ScenarioError, match=r"unknown section \[backstepping\]"):
        io.parse_scenario("[backstepping]\nkx = 1.0\n", controllers=given)
    with pytest.raises(ScenarioError, match="backstepping.kx"):
        with_overrides(s, {"backstepping.kx": 1.0})
    assert io.parse_scenario(scenario_to_toml(s), controllers=given) == s
    assert with_overrides(s, {"fuzzy.kv": 2.0}).fuzzy.kv == 2.0
    assert "[backstepping]" not in scenario_to_toml(s)
