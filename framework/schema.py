"""The JSON Schema (draft 2020-12) of kegon's YAML files, for editors and standard validators.

One schema covers every file kegon reads from ``scenarios/``:

- a **study file** (it has ``study_version``) is checked against the study model;
- a **scenario that extends another** (it has ``extends``) is checked as a partial scenario: the same
  keys and types, none required, since the file it extends supplies the rest;
- any other file is a complete **scenario**.

A component's ``params`` are checked by its implementation: for every registered implementation the
schema holds the parameters of its class's pydantic model, selected by ``impl`` (``if``/``then``), so
an editor knows each parameter's type, bounds, choices and units. ``kegon schema --only scenario``
and ``--only study`` print one of the two file kinds.
"""

from __future__ import annotations

import copy
from typing import Any

from . import registry

DIALECT = "https://json-schema.org/draft/2020-12/schema"
DESCRIPTION = (
    "A kegon file: a study (with study_version), a scenario extending another (with extends: "
    "every key optional), or a complete scenario. Component params are checked by impl."
)


def _rewrite_refs(node: Any, rename: dict[str, str]) -> Any:
    """Every ``$ref`` to ``#/$defs/<name>`` renamed by ``rename``."""
    if isinstance(node, dict):
        out = {}
        for k, v in node.items():
            if k == "$ref" and isinstance(v, str) and v.startswith("#/$defs/"):
                name = v[len("#/$defs/") :]
                out[k] = f"#/$defs/{rename.get(name, name)}"
            else:
                out[k] = _rewrite_refs(v, rename)
        return out
    if isinstance(node, list):
        return [_rewrite_refs(v, rename) for v in node]
    return node


def absorb(schema: dict, name: str, defs: dict, prefix: str = "") -> str:
    """Move a pydantic model schema (and its own ``$defs``) into ``defs``; returns its name there."""
    schema = copy.deepcopy(schema)
    inner = schema.pop("$defs", {})
    rename = {k: f"{prefix}{k}" for k in inner}
    for k, v in inner.items():
        defs[rename[k]] = _rewrite_refs(v, rename)
    defs[name] = _rewrite_refs(schema, rename)
    return name


def _without_required(node: Any, rename: dict[str, str]) -> Any:
    node = _rewrite_refs(node, rename)

    def strip(n):  # the conditions of if/then keep theirs: "if impl is given and is X"
        if isinstance(n, dict):
            return {k: (v if k == "if" else strip(v)) for k, v in n.items() if k != "required"}
        if isinstance(n, list):
            return [strip(v) for v in n]
        return n

    return strip(node)


def numeric(prop: dict, schema: dict) -> bool:
    """Does a parameter hold numbers (so that units apply), not a path, a name, a switch or a mapping?"""
    kinds: set[str] = set()

    def walk(p):
        if "$ref" in p:
            walk(schema.get("$defs", {}).get(p["$ref"].rsplit("/", 1)[-1], {}))
        for key in ("anyOf", "oneOf", "allOf"):
            for q in p.get(key, []):
                walk(q)
        t = p.get("type")
        for name in [t] if isinstance(t, str) else t or []:
            if name == "array":
                walk(p.get("items", {}) if isinstance(p.get("items"), dict) else {})
                for q in p.get("prefixItems", []):
                    walk(q)
            else:
                kinds.add(name)

    walk(prop)
    return bool(kinds & {"number", "integer"})


def _params_by_impl(defs: dict) -> tuple[list[str], list[dict]]:
    """(every implementation name, the if/then rules that check params by impl)."""
    by_impl: dict[str, list[str]] = {}
    for kind, impls in registry.available().items():
        for impl in impls:
            try:
                cls = registry.lookup(kind, impl)
                model = cls.Parameters.model_json_schema()
            except Exception:  # an implementation that cannot be imported: its name is still allowed
                by_impl.setdefault(impl, [])
                continue
            key = f"params.{kind}.{impl}"
            model.setdefault("title", f"{kind}.{impl} parameters")
            by_impl.setdefault(impl, []).append(absorb(model, key, defs, prefix=f"{key}."))
    rules = []
    for impl, keys in sorted(by_impl.items()):
        if not keys:
            continue
        refs = [{"$ref": f"#/$defs/{k}"} for k in keys]
        params = refs[0] if len(refs) == 1 else {"anyOf": refs}
        rules.append(
            {
                "if": {"properties": {"impl": {"const": impl}}, "required": ["impl"]},
                "then": {"properties": {"params": params}},
            }
        )
    return sorted(by_impl), rules


def _scenario_defs(defs: dict) -> None:
    from .scenario import Scenario

    absorb(Scenario.model_json_schema(by_alias=True), "Scenario", defs)
    impls, rules = _params_by_impl(defs)
    comp = defs["ComponentConfig"]
    comp["properties"]["impl"] = {**comp["properties"]["impl"], "enum": impls}
    comp["properties"]["params"] = {
        "type": "object",
        "description": "the implementation's parameters (kegon components KIND lists them)",
    }
    comp["allOf"] = rules
    scenario_keys = [k for k in list(defs) if not k.startswith("params.")]
    rename = {k: f"Partial{k}" for k in scenario_keys}
    for k in scenario_keys:
        defs[rename[k]] = _without_required(defs[k], rename)
    defs["PartialScenario"]["properties"]["extends"] = {
        "type": "string",
        "minLength": 1,
        "description": "the scenario file this one extends (relative to this file): its keys are merged "
        "under this file's, mapping by mapping",
    }
    defs["PartialScenario"]["required"] = ["extends"]


def _study_defs(defs: dict) -> None:
    from .study import Study

    absorb(Study.model_json_schema(), "Study", defs, prefix="Study.")


def json_schema(only: str | None = None) -> dict:
    """The schema of a scenario or study file (``only``: "scenario" or "study" for one of them)."""
    defs: dict = {}
    _scenario_defs(defs)
    _study_defs(defs)
    if only == "scenario":
        body = {
            "if": {"required": ["extends"]},
            "then": {"$ref": "#/$defs/PartialScenario"},
            "else": {"$ref": "#/$defs/Scenario"},
        }
        title = "kegon scenario file"
    elif only == "study":
        body = {"$ref": "#/$defs/Study"}
        title = "kegon study file"
    else:
        body = {
            "if": {"required": ["study_version"]},
            "then": {"$ref": "#/$defs/Study"},
            "else": {
                "if": {"required": ["extends"]},
                "then": {"$ref": "#/$defs/PartialScenario"},
                "else": {"$ref": "#/$defs/Scenario"},
            },
        }
        title = "kegon scenario or study file"
    return {"$schema": DIALECT, "title": title, "description": DESCRIPTION, **body, "$defs": defs}
