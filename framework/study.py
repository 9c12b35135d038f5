"""``kegon study FILE``: speed against accuracy, measured.

A study file names a base scenario, a reference setting (the most accurate affordable) and the settings
to compare, each a list of ``--set`` overrides::

    study_version: 1
    name: cloud-solvers
    base: kegon-falls.yaml               # relative to the study file, or a path
    set: [time.end=2.0]                  # common to every setting
    reference: {name: mgpcg-1e-8, set: [components.cloud.params.tolerance=1e-8]}
    settings:
      - {name: jacobi-40, set: [components.cloud.params.pressure_solver=jacobi]}
    compare:
      measures: [measures.soaring_height, measures.beyond_crest_share, measures.visible_mass]
      field: cloud.cloud_density

Each setting runs alone in a fresh process (one at a time, so that timings do not disturb each other),
after a two-window warm-up in that process so that JIT compilation is not timed:
wall time (and per component), peak memory (the child's max RSS), and the error against the reference
on the final value of each measure (relative) and on the field (relative L2 after linear resampling of
both to the coarser of the two grids). Output: ``results.csv``, a printed table, ``pareto.png`` (error
against time, the frontier marked) and ``results.nc``.
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .core import ScenarioError
from .text import first_paragraph
from .yamlload import load_yaml


class _M(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Setting(_M):
    name: str
    set: list[str] = Field(default_factory=list)


class Compare(_M):
    measures: list[str] = Field(default_factory=list, description="component.port scalars (final value)")
    absolute: list[str] = Field(
        default_factory=list,
        description="measures compared by absolute difference "
        "(shares, whose reference may be near zero); the others relatively",
    )
    field: str | None = Field(None, description="component.port grid field compared at the final frame")


class Study(_M):
    study_version: int = Field(..., ge=1, le=1)
    name: str
    base: str
    set: list[str] = Field(default_factory=list)
    reference: Setting
    settings: list[Setting]
    compare: Compare = Compare()


def is_study(path: str | Path) -> bool:
    """Is ``path`` a study file (a YAML mapping with ``study_version``)?"""
    path = Path(path)
    try:
        data, _ = load_yaml(path.read_text(encoding="utf-8"), str(path))
    except (OSError, UnicodeDecodeError, ScenarioError):
        return False
    return isinstance(data, dict) and "study_version" in data


def load_study(path: str | Path) -> tuple[Study, Path]:
    from .scenario import _errors, _text

    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such study file")
    data, lines = load_yaml(_text(path), str(path))
    try:
        study = Study.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_errors(exc, Study, (), lines, str(path), set())) from None
    base = Path(study.base)
    if not base.is_absolute():
        base = path.parent / base
    if not base.is_file():
        raise ScenarioError(f"{path}: base: {base} does not exist")
    names = [s.name for s in (study.reference, *study.settings)]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{path}: setting names must be unique: {names}")
    return study, base


def validate_study(path: str | Path) -> str:
    """Check a study file, its base with the common overrides and every setting, and the compared
    outputs; raise one ScenarioError with every problem, or return a description."""
    from . import api

    spec, base = load_study(path)
    problems: list[str] = []
    lines = [f"study {spec.name}: base {base}"]
    plan = None
    for label, s in [("reference", spec.reference), *((f"settings[{i}]", s) for i, s in enumerate(spec.settings))]:
        try:
            setup = api.load(base, [*spec.set, *s.set])
        except ScenarioError as exc:
            problems += [f"{path}: {label} ({s.name}): {p}" for p in exc.problems]
            continue
        plan = plan or setup.plan
        lines.append(
            f"  {label} {s.name}: {setup.scenario.time.n_windows} windows of "
            f"{setup.scenario.time.window:g} s, scheme {setup.scenario.coupling.scheme}"
        )
    if plan is not None:
        problems += _compare_problems(spec, plan, path)
    if problems:
        raise ScenarioError(problems)
    return "\n".join(lines)


def _compare_problems(spec: Study, plan, path) -> list[str]:
    """compare.measures, .absolute and .field must name outputs of the base scenario (component.port)."""
    from .text import suggest

    outputs = [f"{n}.{p.name}" for n, node in plan.nodes.items() for p in node.outputs]
    named = [(f"compare.measures[{i}]", m) for i, m in enumerate(spec.compare.measures)]
    named += [(f"compare.absolute[{i}]", m) for i, m in enumerate(spec.compare.absolute)]
    named += [("compare.field", spec.compare.field)] if spec.compare.field else []
    return [
        f"{path}: {where}: {name!r} is not an output of the base scenario{suggest(name, outputs, 'outputs')}"
        for where, name in named
        if name not in outputs
    ]


def _run_setting(base: str, overrides: list[str], out: str) -> dict[str, Any]:
    """In a fresh process: a two-window warm-up (JIT compilation or cache loading), then the timed run;
    report its wall time, per-component wall time and the process's peak memory."""
    import resource
    import shutil
    import tempfile
    import time

    from . import api

    setup = api.load(base, overrides)
    t = setup.scenario.time
    warm = tempfile.mkdtemp(prefix="kegon-warmup-")
    try:
        api.run(
            base,
            out=warm,
            progress=False,
            rerun=False,
            force=True,
            overrides=[*overrides, f"time.end={t.start + 2 * t.window!r}", "output.netcdf=false"],
        )
    finally:
        shutil.rmtree(warm, ignore_errors=True)
    t0 = time.perf_counter()
    res = api.run(base, out=out, overrides=overrides, progress=False, rerun=False, force=True)
    wall = time.perf_counter() - t0
    summary = res.summary
    total = summary["wall_time_s"]
    per = {f"wall_{k}_s": v * total for k, v in summary["wall_share"].items()}
    return {"wall_s": wall, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, **per}


def linear_resample_matrix(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(len(dst), len(src)) matrix of 1-D linear interpolation from cell centres src to dst (clamped)."""
    m = np.zeros((len(dst), len(src)))
    if len(src) == 1:
        m[:, 0] = 1.0
        return m
    pos = np.interp(dst, src, np.arange(len(src)))
    i0 = np.clip(np.floor(pos).astype(int), 0, len(src) - 2)
    w = pos - i0
    m[np.arange(len(dst)), i0] = 1 - w
    m[np.arange(len(dst)), i0 + 1] += w
    return m


def resample(field: np.ndarray, coords: tuple, target: tuple) -> np.ndarray:
    """Separable linear resampling of a 3-d field from coords (x, y, z) to target (x, y, z)."""
    ax, ay, az = (linear_resample_matrix(np.asarray(c), np.asarray(t)) for c, t in zip(coords, target))
    return np.einsum("ia,jb,kc,abc->ijk", ax, ay, az, field, optimize=True)


def field_error(a_ds, b_ds, name: str) -> float:
    """Relative L2 difference of the final frames, on the coarser of the two grids."""
    a, b = a_ds[name].values[-1], b_ds[name].values[-1]
    ca = tuple(a_ds[d].values for d in ("x", "y", "z"))
    cb = tuple(b_ds[d].values for d in ("x", "y", "z"))
    coarse = ca if np.prod(a.shape[:3]) <= np.prod(b.shape[:3]) else cb
    if a.ndim == 4:  # vector field: per component
        ra = np.stack([resample(a[..., i], ca, coarse) for i in range(a.shape[-1])], -1)
        rb = np.stack([resample(b[..., i], cb, coarse) for i in range(b.shape[-1])], -1)
    else:
        ra, rb = resample(a, ca, coarse), resample(b, cb, coarse)
    norm = float(np.linalg.norm(rb))
    return float(np.linalg.norm(ra - rb)) / norm if norm > 0 else float(np.linalg.norm(ra - rb))


def pareto_front(times: list[float], errors: list[float]) -> list[int]:
    """Indices not dominated (no other setting both faster and more accurate), by time."""
    idx = sorted(range(len(times)), key=lambda i: (times[i], errors[i]))
    front, best = [], np.inf
    for i in idx:
        if errors[i] < best:
            front.append(i)
            best = errors[i]
    return front


def study(path: str | Path, out: str | Path | None = None, progress: bool = True, reuse: bool = False) -> Path:
    from . import api

    spec, base = load_study(path)
    out_dir = Path(out) if out else Path("runs") / f"study-{spec.name}"
    out_dir.mkdir(parents=True, exist_ok=True)
    api.load(base, list(spec.set))  # fail early on a bad base or common override
    for s in (spec.reference, *spec.settings):
        api.load(base, [*spec.set, *s.set])
    rows: list[dict[str, Any]] = []
    ctx = multiprocessing.get_context("spawn")
    say = (lambda m: print(m, file=sys.stderr)) if progress else (lambda m: None)
    for s in (spec.reference, *spec.settings):
        timing = out_dir / s.name / "timing.json"
        if reuse and timing.exists():
            say(f"study {spec.name}: reusing {s.name}")
            rows.append({"setting": s.name, "status": "completed", **json.loads(timing.read_text())})
            continue
        say(f"study {spec.name}: running {s.name} ...")
        with ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
            try:
                info = pool.submit(_run_setting, str(base), [*spec.set, *s.set], str(out_dir / s.name)).result()
                timing.write_text(json.dumps(info))
                rows.append({"setting": s.name, "status": "completed", **info})
            except Exception as exc:  # a failed setting is a result of the study, not the end of it
                rows.append({"setting": s.name, "status": "failed", "error": str(exc).splitlines()[0]})
                say(f"  {s.name} failed: {exc}")
    ref = api.Results(out_dir / spec.reference.name)
    ref_measures = _measures(ref, spec.compare.measures)
    ref_field = _field_ds(ref, spec.compare.field)
    for row in rows:
        if row["status"] != "completed":
            continue
        res = api.Results(out_dir / row["setting"])
        for key, value in _measures(res, spec.compare.measures).items():
            r = ref_measures[key]  # the same names as res's: _measures raises on a missing one
            row[key] = value
            relative = key not in spec.compare.absolute and r
            row[f"err_{key}"] = abs(value - r) / abs(r) if relative else abs(value - r)
        if ref_field is not None and spec.compare.field:  # a field was given: _field_ds found it
            row["err_field_l2"] = field_error(
                _field_ds(res, spec.compare.field), ref_field, spec.compare.field.split(".", 1)[1]
            )
    for row in rows:
        errs = [v for k, v in row.items() if k.startswith("err_")]
        row["error"] = (
            row.get("err_field_l2", max(errs) if errs else np.nan) if row["status"] == "completed" else np.nan
        )
    _write(out_dir, rows, spec)
    print(_table(rows))
    return out_dir


def _measures(res, names: list[str]) -> dict[str, float]:
    from .sweep import final_scalars

    values = final_scalars(res)
    missing = [n for n in names if n not in values]
    if missing:
        raise ScenarioError(f"compare.measures: {', '.join(missing)} not recorded; recorded: {', '.join(values)}")
    return {n: values[n] for n in names}


def _field_ds(res, name: str | None):
    if not name:
        return None
    comp, _, port = name.partition(".")
    ds = res.fields(comp)
    if port not in ds:
        raise ScenarioError(f"compare.field: {name} not recorded")
    return ds


def _table(rows) -> str:
    cols = ["setting", "status", "wall_s", "peak_rss_mb", "error"]
    lines = ["  ".join(f"{c:>14}" for c in cols)]
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c, "")
            cells.append(f"{v:>14.4g}" if isinstance(v, float) else f"{v!s:>14}")
        lines.append("  ".join(cells))
    return "\n".join(lines)


def _write(out_dir: Path, rows, spec: Study) -> None:
    columns: list[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns]
    with (out_dir / "results.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)
    import xarray as xr

    data = {
        c: ("setting", [r.get(c, np.nan) for r in rows])
        for c in columns
        if c not in ("setting", "status") and all(isinstance(r.get(c, np.nan), (int, float)) for r in rows)
    }
    ds = xr.Dataset(
        data, coords={"setting": [r["setting"] for r in rows], "status": ("setting", [r["status"] for r in rows])}
    )
    ds.attrs["study"] = spec.name
    ds.to_netcdf(out_dir / "results.nc")
    _pareto_plot(out_dir / "pareto.png", rows, spec)


def _pareto_plot(path: Path, rows, spec: Study) -> None:
    from .plots import pareto_plot

    done = [r for r in rows if r["status"] == "completed" and r["setting"] != spec.reference.name]
    if not done:
        return
    times = [r["wall_s"] for r in done]
    errors = [max(r["error"], 1e-16) for r in done]
    what = (
        f"relative L2 error of {spec.compare.field}" if spec.compare.field else "largest error of the compared measures"
    )
    pareto_plot(
        path,
        [r["setting"] for r in done],
        times,
        errors,
        [r.get("peak_rss_mb", np.nan) for r in done],
        pareto_front(times, errors),
        f"study {spec.name}: against the reference {spec.reference.name}",
        f"{what} [1]",
    )


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="kegon study", description=first_paragraph(__doc__))
    ap.add_argument("study", help="study YAML file")
    ap.add_argument("--out", default=None, help="study directory (default: runs/study-<name>)")
    ap.add_argument(
        "--reuse",
        action="store_true",
        help="reuse settings already run in the study directory (their timing.json); compare again",
    )
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    study(a.study, a.out, progress=not a.quiet, reuse=a.reuse)
    return 0
