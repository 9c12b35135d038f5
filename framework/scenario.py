"""Scenario files: YAML, versioned, validated by pydantic, every problem reported at once.

A problem names its place in the file (``components.cloud.params.pressure_solver``), the line where the
YAML gives one, the bad value and the allowed values or range. Component parameters are validated by
the component's own ``Parameters`` model, found through the registry.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from . import registry
from .core import Parameters, ScenarioError
from .overrides import apply_overrides
from .rundir import NAME_PATTERN, name_problem
from .text import suggest
from .yamlload import load_yaml

SCHEMA_VERSION = 1
SCHEMES = ("gauss-seidel", "jacobi", "implicit")
MAX_WINDOWS = 100_000_000  # coupling windows in one run
MAX_SUBSTEPS = 100_000  # substeps of one component in one window
MAX_EXTENDS = 16  # depth of an ``extends:`` chain


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class TimeConfig(_Model):
    start: float = Field(0.0, description="simulated start time [s]", json_schema_extra={"units": "s"})
    end: float = Field(..., gt=0, description="simulated end time [s]", json_schema_extra={"units": "s"})
    window: float = Field(
        ...,
        gt=0,
        description="coupling window [s]: components exchange data once per window",
        json_schema_extra={"units": "s"},
    )

    @model_validator(mode="after")
    def _whole_windows(self):
        span = self.end - self.start
        if span <= 0:
            raise ValueError(f"end ({self.end}) must be after start ({self.start})")
        if self.window > span:
            raise ValueError(
                f"window ({self.window} s) is longer than the run ({span} s); use a window of at most {span} s"
            )
        n = span / self.window
        if n > MAX_WINDOWS:
            raise ValueError(
                f"the run is {n:.3g} windows of {self.window:g} s; at most {MAX_WINDOWS:.0e} "
                f"are allowed: lengthen the window or shorten the run"
            )
        if abs(n - round(n)) > 1e-6 * max(1.0, n):
            raise ValueError(
                f"the run ({span} s) is not a whole number of windows ({self.window} s); "
                f"nearest whole: end = {self.start + max(1, round(n)) * self.window:g}"
            )
        return self

    @property
    def n_windows(self) -> int:
        return max(1, round((self.end - self.start) / self.window))


class CouplingConfig(_Model):
    scheme: Literal["gauss-seidel", "jacobi", "implicit"] = Field(
        "gauss-seidel",
        description="gauss-seidel: in order, later components see this window's outputs; "
        "jacobi: everyone reads the previous window; implicit: repeat the window with rollback until the "
        "exchanged values settle",
    )
    order: list[str] | None = Field(None, description="explicit stepping order (component names)")
    tolerance: float = Field(1e-6, gt=0, description="implicit: relative change of exchanged values")
    max_iterations: int = Field(20, ge=1, le=1000, description="implicit: iterations per window")


class OutputConfig(_Model):
    every: float | None = Field(
        None,
        gt=0,
        description="time between output frames [s] (default: every window)",
        json_schema_extra={"units": "s"},
    )
    netcdf: bool = Field(True, description="write fields.nc and particles.nc")
    rerun: bool = Field(True, description="write run.rrd for the rerun viewer")
    record: list[str] = Field(
        ["*"],
        description="what to record: 'component' or 'component.port' "
        "('*' for everything). Components nobody consumes and nothing records are not built.",
    )
    exchange: bool | list[str] = Field(
        False,
        description="record every exchanged port every window "
        "(exchange-*.nc) for replay; or a list of 'component.port' to record",
    )
    checkpoint: bool = Field(True, description="write a checkpoint with each frame (for --resume)")
    export: list[Literal["vtk", "ply", "obj", "vdb", "netcdf-flat"]] = Field(
        default_factory=list,
        description="formats `kegon export` writes into RUN_DIR/export when the run completes (needs netcdf: true)",
    )

    @model_validator(mode="after")
    def _export_needs_netcdf(self):
        if self.export and not self.netcdf:
            raise ValueError(f"export {list(self.export)} reads the run's netCDF files; set netcdf: true or export: []")
        return self


class ComponentConfig(_Model):
    kind: str | None = Field(None, description="component kind (default: the component's name)")
    impl: str = Field(..., description="implementation name, see `kegon components`")
    path: str | None = Field(None, description="file the implementation reads (fmu, replay)")
    params: dict[str, Any] = Field(default_factory=dict)


class Connection(_Model):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
    source: str = Field(..., alias="from", description="'component.port' producing the value")
    to: str = Field(..., description="'component.port' consuming it")
    lag: bool | None = Field(None, description="read the previous window's value (breaks a feedback loop)")
    initial: float | None = Field(None, description="value of a lagged edge before the first window")


class SweepConfig(_Model):
    parameters: dict[str, list[Any]] = Field(..., description="dotted path -> values")
    mode: Literal["grid", "zip"] = Field("grid", description="grid: every combination; zip: element-wise")
    replay: Literal["auto", "none"] | list[str] = Field(
        "auto",
        description="sources computed once and replayed in every variant: auto (those the sweep "
        "changes neither directly nor through their static inputs), none, or a list of names (you state that "
        "the sweep's changes do not reach them)",
    )
    seeds: Literal["shared", "spawn"] = Field(
        "shared",
        description="shared: every variant runs with the scenario's seed, so that the variants differ "
        "only by what is swept; spawn: an independent seed per variant",
    )


class Scenario(_Model):
    schema_version: Literal[1] = Field(..., description="version of this file format")
    name: str = Field(
        "scenario",
        pattern=NAME_PATTERN,
        description="names the run directory "
        "(runs/<name>-<time>): letters, digits, '.', '_', '=' and '-', not starting with '.'",
    )
    description: str = ""
    seed: int = Field(0, ge=0)
    time: TimeConfig
    coupling: CouplingConfig = CouplingConfig()
    output: OutputConfig = OutputConfig()
    components: dict[str, ComponentConfig]
    connections: list[Connection] = Field(default_factory=list)
    sweep: SweepConfig | None = None

    def kind_of(self, name: str) -> str:
        return self.components[name].kind or name

    @property
    def frame_windows(self) -> int:
        """Windows between output frames."""
        if self.output.every is None:
            return 1
        return max(1, round(self.output.every / self.time.window))


# ---------------------------------------------------------------------------------------------------
# overrides


# ---------------------------------------------------------------------------------------------------
# validation


def _fmt_loc(loc) -> str:
    return ".".join(str(p) for p in loc) if loc else "(top level)"


def _problem(prefix: tuple, err: dict, lines: dict, source: str, overridden: set) -> str:
    loc = tuple(p for p in (*prefix, *err["loc"]) if p not in ("function-after", "literal"))
    path = _fmt_loc(loc)
    where = source
    for n in range(len(loc), -1, -1):
        if loc[:n] in lines:
            where = f"{source}:{lines[loc[:n]]}"
            break
    if _overridden(path, overridden):
        where = "--set"
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
        if err.get("allowed"):
            msg += suggest(loc[-1], err["allowed"], "allowed keys")
        return f"{where}: {path}: {msg}"
    if err["type"] == "missing":
        return f"{where}: {path}: required key is missing"
    value = err.get("input")
    shown = "" if isinstance(value, (dict, list)) else f" (got {value!r})"
    return f"{where}: {path}: {msg}{shown}"


def _overridden(path: str, overridden: set[str]) -> bool:
    """Did a --set give the value at ``path`` (or a mapping holding it)?"""
    return any(path == o or path.startswith(o + ".") for o in overridden)


def _errors(exc: ValidationError, model: type[BaseModel], prefix, lines, source, overridden) -> list[str]:
    out = []
    for details in exc.errors(include_url=False):
        err: dict[str, Any] = dict(details)
        if err["type"] == "extra_forbidden":
            err["allowed"] = _allowed_keys(model, err["loc"][:-1])
        out.append(_problem(prefix, err, lines, source, overridden))
    return out


def _allowed_keys(model: type[BaseModel], loc) -> list[str]:
    current: Any = model
    for part in loc:
        if isinstance(part, int) or current is None:
            return []
        field = getattr(current, "model_fields", {}).get(part)
        if field is None:
            return []
        ann = field.annotation
        current = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
        if current is None:
            for arg in getattr(ann, "__args__", ()):
                if isinstance(arg, type) and issubclass(arg, BaseModel):
                    current = arg
    if current is None or not hasattr(current, "model_fields"):
        return []
    return sorted((f.alias or name) for name, f in current.model_fields.items())


def _internal(where: str, exc: Exception) -> str:
    """The last resort for an input that a check did not foresee: still a message, never a traceback."""
    return f"{where}: internal error while checking ({type(exc).__name__}: {exc}); please report it"


def _line(lines: dict, source: str, path: tuple) -> str:
    return f"{source}:{lines[path]}" if path in lines else source


def _component_params(data: dict, lines, source, overridden) -> tuple[dict[str, Parameters], list[str]]:
    """Each component's parameters, validated by its implementation's own model."""
    params: dict[str, Parameters] = {}
    problems: list[str] = []
    components = data.get("components")
    if not isinstance(components, dict):
        components = {}
    for name, cfg in components.items():
        if not isinstance(cfg, dict) or not isinstance(name, str):
            continue  # reported by the scenario model
        kind, impl = cfg.get("kind") or name, cfg.get("impl")
        if not isinstance(kind, str) or not isinstance(impl, str) or not isinstance(cfg.get("params", {}), dict):
            continue  # reported by the scenario model: impl and kind are names, params a mapping
        where = (
            "--set"
            if _overridden(f"components.{name}.impl", overridden)
            else _line(lines, source, ("components", name, "impl"))
        )
        try:
            cls = registry.lookup(kind, impl)
        except ScenarioError as exc:
            problems.append(f"{where}: components.{name}.impl: {exc}")
            continue
        except Exception as exc:  # an installed implementation that cannot be imported
            problems.append(f"{where}: components.{name}.impl: {impl!r} cannot be loaded: {type(exc).__name__}: {exc}")
            continue
        raw = dict(cfg.get("params") or {})
        if cfg.get("path") is not None:
            raw.setdefault("path", cfg["path"])
        try:
            params[name] = cls.Parameters.model_validate(raw)
        except ValidationError as exc:
            problems.extend(_errors(exc, cls.Parameters, ("components", name, "params"), lines, source, overridden))
        except Exception as exc:
            problems.append(_internal(f"{where}: components.{name}.params", exc))
    return params, problems


def validate(
    data: Any, *, lines: dict | None = None, source: str = "<scenario>", overrides: Sequence[str] = ()
) -> tuple[Scenario, dict[str, Parameters]]:
    """Validate raw scenario data; returns the scenario and each component's validated parameters.

    Raises one ScenarioError listing every problem.
    """
    lines = lines or {}
    data = copy.deepcopy(data) if data is not None else {}
    if not isinstance(data, dict):
        raise ScenarioError(
            f"{source}: a scenario is a mapping of keys (schema_version, time, components, ...), "
            f"not a {type(data).__name__}"
        )
    overridden, problems = apply_overrides(data, overrides)
    if data.get("schema_version") not in (None, SCHEMA_VERSION):
        problems.append(
            f"{source}: schema_version: {data['schema_version']!r} is not supported; "
            f"this kegon reads schema_version {SCHEMA_VERSION}"
        )
        raise ScenarioError(problems)
    scenario = None
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        problems.extend(_errors(exc, Scenario, (), lines, source, overridden))
    except Exception as exc:
        problems.append(_internal(source, exc))
    params, more = _component_params(data, lines, source, overridden)  # still checked when the rest is bad
    problems.extend(more)
    if scenario is not None:
        problems.extend(_check_names(scenario, lines, source))
        problems.extend(_check_substeps(scenario, params, lines, source))
    if problems:
        raise ScenarioError(problems)
    if scenario is None:  # unreachable: a scenario that failed validation added a problem above
        raise ScenarioError(f"{source}: the scenario did not validate, and no problem was reported")
    return scenario, params


def _check_substeps(s: Scenario, params: dict[str, Parameters], lines, source) -> list[str]:
    """A component's declared largest step must leave a bounded number of substeps per window."""
    out = []
    for name, p in params.items():
        step = getattr(p, "max_step", None)
        if isinstance(step, (int, float)) and step > 0 and s.time.window / step > MAX_SUBSTEPS:
            path = ("components", name, "params", "max_step")
            out.append(
                f"{_line(lines, source, path)}: components.{name}.params.max_step: {step:g} s gives "
                f"{s.time.window / step:.3g} substeps per {s.time.window:g} s window; at most "
                f"{MAX_SUBSTEPS} are allowed"
            )
    return out


def _check_names(s: Scenario, lines, source) -> list[str]:
    out = []
    names = set(s.components)
    for name in s.components:
        problem = name_problem(name)
        if problem:
            out.append(
                f"{_line(lines, source, ('components', name))}: components: {problem}; a component "
                f"name names its group in fields.nc and its entities in run.rrd"
            )
    if s.coupling.order is not None:
        for i, n in enumerate(s.coupling.order):
            if n not in names:
                out.append(
                    f"{source}:{lines.get(('coupling', 'order', i), '?')}: coupling.order[{i}]: "
                    f"no component {n!r}{suggest(n, sorted(names), 'components')}"
                )
    for i, c in enumerate(s.connections):
        for end in ("source", "to"):
            text = getattr(c, end)
            comp, _, port = text.partition(".")
            if comp not in names or not port:
                key = "from" if end == "source" else end
                out.append(
                    f"{source}:{lines.get(('connections', i, key), '?')}: connections[{i}].{key}: "
                    f"{text!r} is not 'component.port' with a component in {sorted(names)}"
                )
    if s.output.every is not None:
        windows = s.output.every / s.time.window
        if windows < 1 - 1e-9 or abs(windows - round(windows)) > 1e-6 * windows:
            out.append(
                f"{source}:{lines.get(('output', 'every'), '?')}: output.every: {s.output.every} s is "
                f"not a whole number of windows ({s.time.window} s)"
            )
    if s.sweep is not None:
        for path, values in s.sweep.parameters.items():
            if not values:
                out.append(f"{source}: sweep.parameters.{path}: give at least one value")
        if s.sweep.mode == "zip" and len({len(v) for v in s.sweep.parameters.values()}) > 1:
            out.append(f"{source}: sweep: mode zip needs lists of equal length")
    return out


def merge(base: dict, child: dict) -> dict:
    """``child`` over ``base``: mappings merge key by key, everything else is replaced."""
    out = dict(base)
    for key, value in child.items():
        out[key] = merge(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def _text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a text file (not UTF-8); a scenario is YAML text") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot be read: {exc.strerror or exc}") from None


def read(path: Path, seen: tuple = ()) -> tuple[Any, dict[tuple, int]]:
    """YAML data of a scenario file with ``extends: other.yaml`` resolved (relative to the file)."""
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    data, lines = load_yaml(_text(path), str(path))
    if isinstance(data, dict) and "extends" in data:
        ref = data.pop("extends")
        if not isinstance(ref, str) or not ref.strip():
            raise ScenarioError(f"{path}: extends: give the file name of the scenario this one extends (got {ref!r})")
        base = Path(ref)
        base = base if base.is_absolute() else path.parent / base
        if base.resolve() in seen or base.resolve() == path.resolve():
            raise ScenarioError(f"{path}: extends: {base} extends itself")
        if len(seen) >= MAX_EXTENDS:
            raise ScenarioError(f"{path}: extends: a chain of more than {MAX_EXTENDS} files")
        parent, _ = read(base, (*seen, path.resolve()))
        if not isinstance(parent, dict):
            raise ScenarioError(
                f"{path}: extends: {base} is not a scenario (it holds a {type(parent).__name__}, not a mapping of keys)"
            )
        data = merge(parent, data)
    return data, lines


def load(source: str | Path | dict, overrides: Sequence[str] = ()) -> tuple[Scenario, dict[str, Parameters]]:
    """Load a scenario from a YAML file path or a dict."""
    if isinstance(source, dict):
        return validate(source, source="<dict>", overrides=list(overrides))
    path = Path(source)
    data, lines = read(path)
    return validate(data, lines=lines, source=str(path), overrides=list(overrides))


def default_path() -> Path:
    """The built-in default scene, shipped inside the package."""
    from importlib.resources import files

    return Path(str(files("kegon.scenarios") / "kegon-falls.yaml"))


def resolved(scenario: Scenario, params: dict[str, Parameters]) -> dict:
    """The scenario as plain data with every default filled in (for the run directory)."""
    data = scenario.model_dump(mode="json", by_alias=True)
    for name, p in params.items():
        data["components"][name]["params"] = p.model_dump(mode="json")
        data["components"][name]["kind"] = scenario.kind_of(name)
        data["components"][name].pop("path", None)
    return data


def json_schema(only: str | None = None) -> dict:
    """The JSON Schema of kegon's files (:mod:`.schema`): scenarios, extending scenarios, studies."""
    from .schema import json_schema as build

    return build(only)
