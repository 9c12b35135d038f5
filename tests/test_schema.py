"""`kegon schema` is a standard JSON Schema that every shipped file meets and that catches what kegon
refuses: unknown keys and parameters, bad choices, unknown implementations, in scenarios, extending
scenarios and study files."""

import copy
from pathlib import Path

import jsonschema
import pytest
from conftest import tiny_falls, toy_pair

from kegon.framework.schema import json_schema
from kegon.framework.yamlload import load_yaml

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
FILES = sorted(SCENARIOS.glob("*.yaml"))


@pytest.fixture(scope="module")
def validator():
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def errors(validator, data) -> list[str]:
    return [f"{'.'.join(map(str, e.absolute_path))}: {e.message}" for e in validator.iter_errors(data)]


def test_there_are_scenarios_studies_and_extending_files():
    texts = [p.read_text() for p in FILES]
    assert any("study_version" in t for t in texts) and any("extends:" in t for t in texts)
    assert any("schema_version" in t for t in texts)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_every_shipped_file_validates(validator, path):
    data, _ = load_yaml(path.read_text(), str(path))  # what kegon reads (YAML 1.1 as PyYAML reads it)
    assert errors(validator, data) == []


def test_component_parameters_are_typed_by_implementation(validator):
    assert errors(validator, tiny_falls()) == []
    cases = {
        "grdi": lambda d: d["components"]["cloud"]["params"].update(grdi=[8, 8, 8]),
        "pressure_solver": lambda d: d["components"]["cloud"]["params"].update(pressure_solver="multigrid"),
        "spacing": lambda d: d["components"]["stream"]["params"].update(spacing="fine"),
        "impl": lambda d: d["components"]["cloud"].update(impl="stable-fluid"),
        "hold": lambda d: d["components"].update(
            left={"kind": "toy", "impl": "linear-ode", "params": {"hold": "cubic"}}
        ),
    }
    for name, change in cases.items():
        data = copy.deepcopy(tiny_falls())
        change(data)
        found = errors(validator, data)
        assert found, f"the schema accepts a bad {name}"
        assert any(name in e or name in str(e) for e in found) or name in ("impl",), found


def test_a_parameter_of_another_implementation_is_refused(validator):
    data = toy_pair()
    data["components"]["left"]["params"]["pressure_solver"] = "cg"  # a cloud parameter on a toy ODE
    assert any("pressure_solver" in e for e in errors(validator, data))


def test_an_extending_file_needs_no_required_keys_but_is_checked(validator):
    assert (
        errors(
            validator,
            {"extends": "kegon-falls.yaml", "name": "child", "components": {"cloud": {"params": {"grid": [8, 8, 8]}}}},
        )
        == []
    )
    assert errors(validator, {"extends": "kegon-falls.yaml", "tiem": {"end": 1.0}})
    assert errors(
        validator,
        {"extends": "kegon-falls.yaml", "components": {"cloud": {"impl": "stable-fluids", "params": {"grdi": 1}}}},
    )
    assert errors(validator, {"name": "no-extends"})  # a complete scenario needs its required keys


def test_study_files_are_checked(validator):
    study = {
        "study_version": 1,
        "name": "s",
        "base": "kegon-falls.yaml",
        "reference": {"name": "r"},
        "settings": [{"name": "a", "set": ["time.end=1.0"]}],
    }
    assert errors(validator, study) == []
    assert errors(validator, {**study, "setings": []})
    assert errors(validator, {**study, "compare": {"field": 3}})
