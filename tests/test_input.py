"""No input gives a traceback: every case reported in issue 12, then a property-based fuzz over scenario
documents and --set overrides (api.load only, nothing runs)."""

import os
import subprocess
import sys
import textwrap
import time

import pytest
import yaml
from conftest import toy_pair
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from kegon.framework import api
from kegon.framework.core import ScenarioError

TOY = yaml.safe_dump(toy_pair(), sort_keys=False)


def _problems(source, overrides=()):
    with pytest.raises(ScenarioError) as info:
        api.load(source, list(overrides))
    return "\n".join(info.value.problems)


def _edited(**changes):
    data = toy_pair()
    for path, value in changes.items():
        node = data
        *head, last = path.split("__")
        for key in head:
            node = node[key]
        node[last] = value
    return data


@pytest.mark.parametrize(
    "change,where",
    [
        ({"components__left__impl": ["linear-ode"]}, "components.left.impl"),
        ({"components__left__impl": {"a": 1}}, "components.left.impl"),
        ({"components__left__kind": ["toy"]}, "components.left.kind"),
        ({"components__left__kind": {"toy": 1}}, "components.left.kind"),
        ({"components__left__params": 3}, "components.left.params"),
        ({"components__left__params": [1, 2]}, "components.left.params"),
        ({"time__end": float("inf")}, "time.end"),
        ({"time__end": float("nan")}, "time.end"),
        ({"time__window": 1e-300}, "time: Value error, the run is 2e+300 windows"),
        ({"components__left__params": {"max_step": 1e-300}}, "components.left.params.max_step"),
    ],
    ids=[
        "impl-list",
        "impl-map",
        "kind-list",
        "kind-map",
        "params-scalar",
        "params-list",
        "end-inf",
        "end-nan",
        "tiny-window",
        "tiny-max-step",
    ],
)
def test_bad_values_are_scenario_errors_with_their_key_path(change, where):
    assert where.replace("Value error, ", "") in _problems(_edited(**change))


YAML_CASES = {  # a snippet put first in the toy scenario, in place of the keys it defines
    "unknown tag": ("name: !foo x", "s.yaml:1: name: the tag !foo is not allowed"),
    "int tag on text": ("seed: !!int zz", "s.yaml:1: seed: 'zz' is not a valid !!int"),
    "bool tag on 0": ("seed: !!bool 0", "s.yaml:1: seed: '0' is not a valid !!bool"),
    "python tag": ("name: !!python/name:os.system", "the tag !!python/name:os.system is not allowed"),
    "python object": ("name: !!python/object/apply:os.system [echo]", "is not allowed"),
    "complex key": ("? [1, 2]\n: 3", "s.yaml:1: (top level): a mapping key must be a plain value"),
    "inf end": ("time: {end: .inf, window: 0.1}", "s.yaml:1: time.end: Input should be a finite number"),
    "duplicate key": ("seed: 1\nseed: 2", "s.yaml:2: (top level): the key 'seed' appears twice"),
}


@pytest.mark.parametrize("case", list(YAML_CASES))
def test_bad_yaml_is_a_scenario_error_with_its_line(tmp_path, case):
    snippet, message = YAML_CASES[case]
    rest = {k: v for k, v in toy_pair().items() if not snippet.startswith(f"{k}:") and f"\n{k}:" not in snippet}
    path = tmp_path / "s.yaml"
    path.write_text(snippet + "\n" + yaml.safe_dump(rest, sort_keys=False))
    assert message in _problems(path)


ALIAS_BOMB = textwrap.dedent("""\
    a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]
    b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
    c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
    d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
    e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]
    f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]
    g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]
    h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]
    i: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]
    """)


def test_an_alias_bomb_stops_at_the_node_budget(tmp_path):
    assert len(ALIAS_BOMB) < 400  # the 9^9 lols of the issue
    path = tmp_path / "bomb.yaml"
    path.write_text(ALIAS_BOMB)
    t0 = time.perf_counter()
    assert "expands to more than 100000 nodes" in _problems(path)
    assert time.perf_counter() - t0 < 5


@pytest.mark.parametrize("base,kind", [("- 1\n- 2\n", "list"), ("42\n", "int"), ("", None)])
def test_extends_naming_a_file_that_is_not_a_mapping(tmp_path, base, kind):
    (tmp_path / "base.yaml").write_text(base)
    (tmp_path / "child.yaml").write_text("extends: base.yaml\nname: child\n")
    text = _problems(tmp_path / "child.yaml")
    if kind:
        assert f"extends: {tmp_path / 'base.yaml'} is not a scenario (it holds a {kind}" in text
    else:
        assert "schema_version: required" in text  # an empty base is an empty mapping


@pytest.mark.parametrize("value", ["[base.yaml]", "{a: 1}", "7", "''"])
def test_extends_must_name_a_file(tmp_path, value):
    (tmp_path / "child.yaml").write_text(f"extends: {value}\n")
    assert "extends: give the file name" in _problems(tmp_path / "child.yaml")


@pytest.mark.parametrize(
    "override,message",
    [
        ("time.end=!!python/name:os.system", "the tag !!python/name:os.system is not allowed"),
        ("seed=!!int zz", "'zz' is not a valid !!int"),
        ("coupling.order.0.x.y=1", "the path does not exist"),
        ("time.end=.inf", "time.end: Input should be a finite number"),
    ],
)
def test_bad_overrides_are_scenario_errors(override, message):
    assert message in _problems(toy_pair(), [override])


@pytest.mark.parametrize("text,kind", [("42\n", "int"), ("- a\n", "list"), ("just text\n", "str")])
def test_a_scenario_that_is_not_a_mapping_from_the_cli(tmp_path, text, kind):
    (tmp_path / "s.yaml").write_text(text)
    out = subprocess.run(
        [sys.executable, "-m", "kegon.framework.cli", "validate", str(tmp_path / "s.yaml")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert f"a scenario is a mapping of keys (schema_version, time, components, ...), not a {kind}" in out.stderr


# ---------------------------------------------------------------------------------------------------
# the fuzz: mutate a valid toy scenario at known and unknown paths, as data and as YAML text


def _dump(data) -> str:
    return yaml.dump(
        data, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False, allow_unicode=True
    ).strip()


PATHS = [
    "name",
    "seed",
    "schema_version",
    "description",
    "time",
    "time.end",
    "time.window",
    "time.start",
    "coupling",
    "coupling.scheme",
    "coupling.order",
    "coupling.order.0",
    "coupling.tolerance",
    "coupling.max_iterations",
    "output",
    "output.every",
    "output.record",
    "output.exchange",
    "output.checkpoint",
    "components",
    "components.left",
    "components.left.impl",
    "components.left.kind",
    "components.left.params",
    "components.left.params.a",
    "components.left.params.max_step",
    "components.left.params.hold",
    "components.left.path",
    "components.right",
    "components.new",
    "components.new.impl",
    "connections",
    "connections.0",
    "connections.0.from",
    "connections.0.to",
    "connections.0.lag",
    "connections.0.initial",
    "sweep",
    "sweep.parameters",
    "sweep.mode",
    "extends",
    "unknown",
    "components.right.params",
]
NAMES = [
    "linear-ode",
    "toy",
    "fmu",
    "replay",
    "source",
    "sink",
    "../x",
    "",
    "*",
    "left.x",
    "right.u",
    "gauss-seidel",
    "implicit",
    "constant",
    "base.yaml",
    "list.yaml",
    "42.yaml",
    "missing.yaml",
]
YAML_SNIPPETS = [
    "!foo 1",
    "!!int zz",
    "!!bool 0",
    "!!python/name:os.system",
    "[1, 2",
    "*nowhere",
    "&a [*a]",
    "!!binary aGk=",
    "{? [1]: 2}",
    ".inf",
    "-.inf",
    ".nan",
    "!!float x",
    "2001-12-14",
    "!!set {a}",
    "0x1F",
    "1e-300",
    "~",
    "'",
    "{a: 1, a: 2}",
    "[[[[[[]]]]]]",
    "!!map [1]",
    "!!seq {a: 1}",
    "{<<: 3}",
    "{<<: {a: 1}, b: 2}",
    "!!str",
    "!!null x",
    "9" * 40,
    "-1",
    "[]",
    "{}",
    "|\n  text",
]

leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=6),
    st.sampled_from(NAMES),
)
value = st.one_of(
    leaf,
    leaf,
    st.lists(leaf, max_size=3),
    st.dictionaries(st.sampled_from(NAMES), leaf, max_size=2),
    st.lists(st.lists(leaf, max_size=2), max_size=2),
)
path = st.one_of(
    st.sampled_from(PATHS),
    st.sampled_from(PATHS),
    st.lists(st.sampled_from(PATHS + ["0", "x", "-1", "99"]), min_size=1, max_size=3).map(".".join),
)
mutation = st.tuples(st.sampled_from(["set", "set", "delete"]), path, value)
override_value = st.one_of(st.sampled_from(YAML_SNIPPETS), value.map(_dump), st.text(max_size=8))
override = st.one_of(
    st.tuples(path, override_value).map(lambda pv: f"{pv[0]}={pv[1]}"),
    st.tuples(path, override_value).map(lambda pv: f"{pv[0]}={pv[1]}"),
    st.text(max_size=10),
)


def _mutate(data, op, dotted, v):
    node, keys = data, dotted.split(".")
    for key in keys[:-1]:
        if isinstance(node, dict) and key in node:
            node = node[key]
        elif isinstance(node, list) and key.isdigit() and int(key) < len(node):
            node = node[int(key)]
        else:
            return
    last = keys[-1]
    if isinstance(node, dict):
        if op == "delete":
            node.pop(last, None)
        else:
            node[last] = v
    elif isinstance(node, list) and last.isdigit() and int(last) < len(node):
        node[int(last)] = v


def _as_yaml(data, snippets, data_strategy):
    try:
        lines = _dump(data).splitlines()
    except (yaml.YAMLError, ValueError):
        return None
    for snippet in snippets:
        candidates = [i for i, line in enumerate(lines) if ": " in line]
        if candidates:
            i = data_strategy.draw(st.sampled_from(candidates))
            lines[i] = lines[i].split(": ", 1)[0] + ": " + snippet.replace("\n", "\n" + " " * 8)
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    (folder / "base.yaml").write_text(TOY)
    (folder / "list.yaml").write_text("- 1\n- 2\n")
    (folder / "42.yaml").write_text("42\n")
    return folder


def _only_scenario_errors(source, overrides):
    try:
        api.load(source, overrides)
        event("valid")
    except ScenarioError as exc:
        event("ScenarioError: " + exc.problems[0].split(": ")[-1][:30])
        assert exc.problems and all(isinstance(p, str) and p for p in exc.problems)
        internal = [p for p in exc.problems if "internal error" in p]
        assert not internal, internal  # every problem was foreseen by a check, not caught by the last net


FUZZ_EXAMPLES = int(os.environ.get("KEGON_FUZZ_EXAMPLES", "1000"))


@settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    database=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    mutations=st.lists(mutation, min_size=1, max_size=4),
    overrides=st.lists(override, max_size=3),
    snippets=st.lists(st.sampled_from(YAML_SNIPPETS), max_size=1),
    as_text=st.booleans(),
    data=st.data(),
)
def test_fuzzed_scenarios_and_overrides_give_only_scenario_errors(
    fuzz_dir, mutations, overrides, snippets, as_text, data
):
    doc = toy_pair()
    for op, dotted, v in mutations:
        _mutate(doc, op, dotted, v)
    if as_text or snippets:
        text = _as_yaml(doc, snippets, data)
        if text is not None:
            path = fuzz_dir / "doc.yaml"
            path.write_text(text)
            _only_scenario_errors(path, overrides)
            return
    _only_scenario_errors(doc, overrides)
