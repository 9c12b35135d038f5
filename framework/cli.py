"""The ``kegon`` command: a thin wrapper over :mod:`kegon.framework.api`.

Bad input never shows a traceback: every problem is printed with its place and the exit code is 2.
A failure during a run (SimulationError, or a file that cannot be written) exits with 1; a run stopped
by SIGINT, SIGTERM or SIGHUP exits with 128 + the signal's number (130, 143, 129) after printing the
command that continues it. Each keeps what was written.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from importlib.metadata import entry_points
from typing import Any

from . import api, registry
from . import scenario as scen
from .core import DataKind, KegonError, KegonWarning, ScenarioError, SimulationError
from .schema import numeric
from .text import first_paragraph, plain


def _add_scenario_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "scenario", nargs="?", default=None, help="scenario YAML file (default: the built-in kegon-falls scene)"
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="override a value, e.g. --set components.cloud.params.grid=[40,40,40] (repeatable)",
    )
    p.add_argument("--scheme", choices=scen.SCHEMES, default=None, help="coupling scheme (overrides the file)")


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="kegon", description="Waterfall with spray cloud: coupled solver components.")
    ap.add_argument("--version", action="version", version=f"kegon {_version()}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("run", help="run a scenario into a run directory")
    _add_scenario_args(p)
    p.add_argument("--out", default=None, help="run directory (default: runs/<name>-<timestamp>)")
    p.add_argument("--force", action="store_true", help="overwrite an existing run directory")
    p.add_argument("--resume", default=None, metavar="DIR", help="continue a killed run from its last checkpoint")
    p.add_argument("--no-rerun", action="store_true", help="do not write run.rrd (nor, on --resume, run-resumed-K.rrd)")
    p.add_argument("--spawn-viewer", action="store_true", help="also stream to a live rerun viewer")
    p.add_argument("--quiet", action="store_true", help="no progress bar or report")

    p = sub.add_parser(
        "validate",
        help="check a scenario and its component graph, or a study file and every setting, without running anything",
    )
    _add_scenario_args(p)

    p = sub.add_parser("components", help="list kinds, implementations, ports and parameters")
    p.add_argument("kind", nargs="?", default=None, help="only this kind")
    p.add_argument("--json", action="store_true", help="machine-readable output")

    p = sub.add_parser(
        "schema",
        help="print the JSON Schema of kegon's files: scenarios (also those that extend another) and study files",
    )
    p.add_argument(
        "--only",
        choices=("scenario", "study"),
        default=None,
        help="the schema of one kind of file (default: both, told apart by study_version)",
    )

    p = sub.add_parser("bench", help="run a benchmark: kegon bench NAME --help")
    p.add_argument("name", help="benchmark name (" + ", ".join(sorted(_benchmarks())) + ")")
    p.add_argument("args", nargs=argparse.REMAINDER, help="arguments of the benchmark")

    for name, _ep in sorted(_commands().items()):
        p = sub.add_parser(name, help=f"see kegon {name} --help", add_help=False)
        p.add_argument("args", nargs=argparse.REMAINDER)
    return ap


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("kegon")
    except PackageNotFoundError:
        return "(not installed)"


def _benchmarks() -> dict:
    return {ep.name: ep for ep in entry_points(group="kegon.benchmarks")}


def _commands() -> dict:
    """Further sub-commands (sweep, render, study) registered by the package."""
    return {ep.name: ep for ep in entry_points(group="kegon.commands")}


def cmd_run(a) -> int:
    if a.resume:
        if a.scenario or a.overrides or a.out or a.scheme or a.force:
            raise ScenarioError(
                "--resume DIR continues the scenario stored in DIR, in DIR; give no scenario, "
                "--set, --scheme, --out or --force"
            )
        res = api.resume(a.resume, progress=not a.quiet, rerun=False if a.no_rerun else None)
    else:
        setup = api.load(a.scenario, a.overrides, a.scheme)
        if not a.quiet:
            print(setup.describe(), file=sys.stderr)
        res = api.run(
            setup,
            out=a.out,
            rerun=False if a.no_rerun else None,
            spawn_viewer=a.spawn_viewer,
            progress=not a.quiet,
            force=a.force,
        )
    try:
        summary = res.summary
    except (OSError, ValueError):  # a run killed while it completed has no summary; its frames are there
        summary = None
    if not a.quiet:
        print(
            f"{summary['status']}: {summary['windows']} windows, t = {summary['sim_time_s']:g} s, "
            f"wall {summary['wall_time_s']:.1f} s -> {res.run_dir}"
            if summary
            else f"done -> {res.run_dir}"
        )
    return 0


def cmd_validate(a) -> int:
    from .study import is_study, validate_study

    if a.scenario and is_study(a.scenario):
        if a.overrides or a.scheme:
            raise ScenarioError("validate STUDY: a study's settings are its own --set lists; give no --set or --scheme")
        print(validate_study(a.scenario))
        print("valid")
        return 0
    setup = api.load(a.scenario, a.overrides, a.scheme)
    print(setup.describe())
    print("valid")
    return 0


def _param_rows(cls) -> list[dict]:
    schema = cls.Parameters.model_json_schema()
    rows = []
    for name, field in cls.Parameters.model_fields.items():
        prop = schema.get("properties", {}).get(name, {})
        bounds = {k: prop[k] for k in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum") if k in prop}
        enum = prop.get("enum") or [c.get("const") for c in prop.get("anyOf", []) if "const" in c] or None
        default = field.default_factory() if field.default_factory is not None else field.default
        units = (field.json_schema_extra or {}).get("units", "") if isinstance(field.json_schema_extra, dict) else ""
        rows.append(
            {
                "name": name,
                "default": None if field.is_required() else _plain(default),
                "required": field.is_required(),
                "units": units if numeric(prop, schema) else "",
                "bounds": bounds,
                "choices": enum,
                "description": field.description or "",
            }
        )
    return rows


def _plain(x):
    try:
        json.dumps(x)
        return x
    except TypeError:
        return getattr(x, "model_dump", lambda: str(x))()


def cmd_components(a) -> int:
    found = registry.available()
    out: list[dict[str, Any]] = []
    entry: dict[str, Any]
    for kind, impls in found.items():
        if a.kind and kind not in (a.kind, "*"):
            continue
        for impl in impls:
            cls = registry.lookup(kind, impl)
            entry = {
                "kind": kind,
                "impl": impl,
                "class": f"{cls.__module__}.{cls.__qualname__}",
                "doc": plain(cls.__doc__).strip(),
                "parameters": _param_rows(cls),
            }
            try:
                ins, outs = cls.ports(cls.Parameters())
                entry["inputs"] = [_port_row(p) for p in ins]
                entry["outputs"] = [_port_row(p) for p in outs]
            except Exception:  # ports that depend on a file (fmu, replay) cannot be listed without one
                entry["inputs"] = entry["outputs"] = "from the file given in params.path"
            out.append(entry)
    if a.json:
        print(json.dumps(out, indent=2, default=str))
        return 0
    for e in out:
        print(f"{e['kind']}.{e['impl']}  ({e['class']})")
        doc = first_paragraph(e["doc"])
        if doc:
            print(f"  {doc}")
        for direction in ("inputs", "outputs"):
            ports = e[direction]
            if isinstance(ports, str):
                print(f"  {direction}: {ports}")
                continue
            for p in ports:
                flags = [
                    f
                    for f, on in (("optional", not p["required"] and direction == "inputs"), ("lagged", p["lag"]))
                    if on
                ]
                units = "" if p["static"] else f"[{p['units']}] "  # geometry carries no unit
                print(
                    f"  {direction[:-1]:<6} {p['name']:<24} {p['kind']:<10} {units}"
                    f"{'(' + ','.join(p['dims']) + ')' if p['dims'] else ''} {' '.join(flags)}"
                )
        for r in e["parameters"]:
            extra = []
            if r["choices"]:
                extra.append("one of " + ", ".join(map(str, r["choices"])))
            extra += [f"{k}={v}" for k, v in r["bounds"].items()]
            default = "required" if r["required"] else f"= {r['default']!r}"
            units = f" [{r['units']}]" if r["units"] else ""
            print(
                f"  param  {r['name']:<24} {default}{units} {'; '.join(extra)}"
                f"{'  ' + plain(r['description']) if r['description'] else ''}"
            )
        print()
    return 0


def _port_row(p) -> dict:
    return {
        "name": p.name,
        "kind": p.kind.value,
        "units": p.units,
        "dtype": p.dtype,
        "dims": list(p.dims),
        "required": p.required,
        "lag": p.lag,
        "description": p.description,
        "static": p.kind is DataKind.GEOMETRY,
    }


def cmd_schema(a) -> int:
    print(json.dumps(scen.json_schema(a.only), indent=2))
    return 0


def cmd_bench(a) -> int:
    benches = _benchmarks()
    if a.name not in benches:
        raise ScenarioError(f"bench: no benchmark {a.name!r}; available: {', '.join(sorted(benches)) or 'none'}")
    return int(benches[a.name].load()(list(a.args)) or 0)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """kegon's own warnings as one line for the user; others as Python prints them."""
    if issubclass(category, KegonWarning):
        print(f"kegon: warning: {message}", file=sys.stderr if file is None else file)
    else:
        _python_showwarning(message, category, filename, lineno, file, line)


_python_showwarning = warnings.showwarning


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    warnings.showwarning = _show_warning
    extra = _commands()
    if argv and argv[0] in extra:
        try:
            return int(extra[argv[0]].load()(argv[1:]) or 0)
        except KegonError as exc:
            return _report(exc)
        except KeyboardInterrupt as exc:
            return _interrupted(exc)
    a = parser().parse_args(argv)
    handler = {
        "run": cmd_run,
        "validate": cmd_validate,
        "components": cmd_components,
        "schema": cmd_schema,
        "bench": cmd_bench,
    }[a.command]
    try:
        return handler(a)
    except KegonError as exc:
        return _report(exc)
    except BrokenPipeError:  # the reader went away (kegon schema | head): nothing more to say
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (stdout for the rest of the process)
        return 0
    except OSError as exc:  # a file kegon had to read or write, named, on one line
        print(f"kegon: error: {exc.filename or ''}{': ' if exc.filename else ''}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        return _interrupted(exc)


def _interrupted(exc: KeyboardInterrupt) -> int:
    run_dir = getattr(exc, "run_dir", None)
    name = getattr(exc, "signal_name", "SIGINT")
    if run_dir is None:
        print(f"kegon: interrupted by {name}", file=sys.stderr)
    else:
        print(
            f"kegon: interrupted by {name}; every completed frame and the last checkpoint are kept. "
            f"Continue with: {api.resume_command(run_dir)}",
            file=sys.stderr,
        )
    return getattr(exc, "exit_code", 130)


def _report(exc: KegonError) -> int:
    if isinstance(exc, ScenarioError):
        print(f"kegon: {len(exc.problems)} problem{'s' if len(exc.problems) != 1 else ''}:", file=sys.stderr)
        for p in exc.problems:
            print(f"  {p}", file=sys.stderr)
        return 2
    kind = "simulation failed" if isinstance(exc, SimulationError) else "error"
    print(f"kegon: {kind}: {exc}", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
