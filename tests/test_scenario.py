"""Scenario loading: every problem at once, with its place, the bad value and what is allowed."""

import textwrap

import pytest
from conftest import toy_pair

from kegon.framework import api, scenario
from kegon.framework.core import ScenarioError

BAD = textwrap.dedent("""\
    schema_version: 1
    name: bad
    time: {end: 1.0, window: 0.3}
    coupling: {scheme: gauss-sidel}
    output: {evry: 0.1}
    components:
      left:
        kind: toy
        impl: linear-ode
        params: {a: -1.0, hold: cubic, colour: red}
      right: {kind: toy, impl: linear-odee}
    """)


def problems_of(text, tmp_path, overrides=()):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        scenario.load(path, overrides)
    return info.value.problems


def test_every_problem_is_reported_at_once_with_lines(tmp_path):
    problems = problems_of(BAD, tmp_path)
    text = "\n".join(problems)
    assert len(problems) >= 6, text
    assert any("s.yaml:3" in p and "whole number of windows" in p for p in problems), text
    assert any(
        "s.yaml:4" in p and "coupling.scheme" in p and "'gauss-seidel'" in p and "gauss-sidel" in p for p in problems
    ), text
    assert any("s.yaml:5" in p and "output.evry" in p and "unknown key" in p and "every" in p for p in problems), text
    assert any("s.yaml:10" in p and "components.left.params.hold" in p and "'constant'" in p for p in problems), text
    assert any("components.left.params.colour" in p and "unknown key" in p and "hold" in p for p in problems), text
    assert any("s.yaml:11" in p and "linear-odee" in p and "linear-ode" in p and "registered" in p for p in problems), (
        text
    )


def test_bounds_are_named(tmp_path):
    data = toy_pair()
    data["time"]["window"] = -1
    with pytest.raises(ScenarioError) as info:
        scenario.load(data)
    assert any("time.window" in p and "greater than 0" in p and "-1" in p for p in info.value.problems)


def test_schema_version_is_required_and_checked():
    data = toy_pair()
    data["schema_version"] = 7
    with pytest.raises(ScenarioError, match="schema_version: 7 is not supported"):
        scenario.load(data)
    del data["schema_version"]
    with pytest.raises(ScenarioError, match="schema_version: required"):
        scenario.load(data)


def test_window_longer_than_the_run_is_refused():
    data = toy_pair(window=3.0, end=2.0)
    with pytest.raises(ScenarioError, match="longer than the run"):
        scenario.load(data)


def test_overrides_are_applied_and_validated_like_the_file():
    sc, params = scenario.load(toy_pair(), ["time.end=1.0", "components.left.params.a=-2"])
    assert sc.time.end == 1.0 and params["left"].a == -2.0
    with pytest.raises(ScenarioError) as info:
        scenario.load(toy_pair(), ["components.left.params.hold=cubic", "time.window=abc"])
    text = "\n".join(info.value.problems)
    assert "--set: components.left.params.hold" in text and "--set: time.window" in text
    with pytest.raises(ScenarioError, match="expected dotted.path=value"):
        scenario.load(toy_pair(), ["time.end"])


def test_not_yaml_names_the_line(tmp_path):
    problems = problems_of("schema_version: 1\ntime: {end: 1\n  window: [\n", tmp_path)
    assert problems[0].startswith(str(tmp_path / "s.yaml") + ":") and "not valid YAML" in problems[0]


def test_resolved_scenario_fills_every_default():
    setup = api.load(toy_pair())
    data = setup.resolved()
    assert data["components"]["left"]["params"]["hold"] == "constant"
    assert data["coupling"]["max_iterations"] == 50 and data["output"]["record"] == ["*"]
    again = api.load(data)  # the resolved scenario is itself a valid scenario
    assert again.resolved() == data


def test_json_schema_describes_the_file():
    schema = scenario.json_schema()["$defs"]["Scenario"]
    assert "schema_version" in schema["required"] and "components" in schema["properties"]


def test_a_scenario_extends_another(tmp_path):
    import yaml

    (tmp_path / "base.yaml").write_text(yaml.safe_dump(toy_pair()))
    (tmp_path / "child.yaml").write_text("extends: base.yaml\nname: child\ncomponents: {left: {params: {a: -3.0}}}\n")
    sc, params = scenario.load(tmp_path / "child.yaml")
    assert sc.name == "child" and params["left"].a == -3.0 and params["left"].b == 0.5  # merged, not replaced
    (tmp_path / "loop.yaml").write_text("extends: loop.yaml\n")
    with pytest.raises(ScenarioError, match="extends itself"):
        scenario.load(tmp_path / "loop.yaml")
