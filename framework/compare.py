"""Whether two runs differ by more than the noise: ``kegon compare RUN REF --noise NOISE [NOISE ...]``.

A change to the code that reorders floating-point operations (a faster kernel, another thread
count, another compiler) changes the bits of a coupled run, and the flow amplifies those
differences: after 15 s they are no longer round-off. Such a change is judged by what the same
computation does when only its noise changes. ``REF`` is the run before the change, ``RUN`` the run
after it (same scenario, same seed), each ``NOISE`` a run of the code before the change with only
the noise changed: another seed (the physical noise of the spray's random draws), or an input moved
by one float32 ulp (round-off). The ulp must enter the computation the change touches: at paper scale
``--set components.stream.params.sound_speed=30.000002`` and ``--set
components.atmosphere.params.surface_temperature=-5.0000005`` are the tight floor, while the entry
velocity's ulp shifts the parcels' emission there and is as large as a seed; in the default scene the
sound speed does not act (its SPH pressure is 0) and the temperature's ulp stays below the stream's
float32 resolution, so for a change to the stream the entry velocity's ulp
(``components.stream.params.entry_velocity=2.0000002``) is the floor there (0.01-0.2 of a seed).

Every recorded output with a time axis (``fields.nc``: the grid fields and the scalars) is compared
at the frames both runs have. Its *difference* from REF is max over the frames of ‖A − REF‖₂,
divided by the largest ‖REF‖₂ of those frames (so that a quantity that starts at zero is not judged by
its first frames); its *noise* the largest difference of a NOISE run; the *ratio* the first over the
second. A ratio up to 1 (``--factor``) is within the noise; ``--check`` makes the command fail
(exit 1) when an output is beyond it. Outputs of integer type and labels are skipped.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np

from .core import ScenarioError
from .text import first_paragraph


@dataclasses.dataclass
class Row:
    """One output: its difference from REF, the noise, their ratio and the verdict."""

    name: str
    units: str
    difference: float
    noise: float
    identical: bool
    frames: int  # the frames compared: those RUN, REF and every NOISE have

    @property
    def ratio(self) -> float:
        if self.difference == 0.0:
            return 0.0
        return self.difference / self.noise if self.noise > 0.0 else math.inf

    def verdict(self, factor: float) -> str:
        if self.identical:
            return "identical"
        return "within" if self.ratio <= factor else "BEYOND"


def _open(run_dir: str | Path):
    import netCDF4

    path = Path(run_dir) / "fields.nc"
    if not path.is_file():
        raise ScenarioError(f"{run_dir}: no fields.nc (a run directory of `kegon run` holds one)")
    return netCDF4.Dataset(path)


def outputs(run_dir: str | Path, components: list[str] | None = None) -> tuple[np.ndarray, dict]:
    """(frame times [s], {component.port: (values over time, units)}) of a run's ``fields.nc``: its
    complete frames (``frames_written``: a killed run's last frame may be partly written)."""
    with _open(run_dir) as nc:
        frames = int(getattr(nc, "frames_written", len(nc["time"])))
        times = np.asarray(nc["time"][:frames], float)
        unknown = sorted(set(components or ()) - set(nc.groups))
        if unknown:
            raise ScenarioError(
                f"{run_dir}: no component {', '.join(unknown)} in fields.nc; it holds {', '.join(nc.groups)}"
            )
        found: dict[str, tuple[np.ndarray, str]] = {}
        for comp, group in nc.groups.items():
            if components and comp not in components:
                continue
            for name, var in group.variables.items():
                if not var.dimensions or var.dimensions[0] != "time" or var.dtype.kind != "f":
                    continue
                found[f"{comp}.{name}"] = (np.asarray(var[:frames], np.float64), getattr(var, "units", ""))
    return times, found


def _common_frames(t_a: np.ndarray, t_b: np.ndarray, a: str, b: str) -> tuple[np.ndarray, np.ndarray]:
    t_a, t_b = np.round(t_a, 9), np.round(t_b, 9)
    common = np.intersect1d(t_a, t_b)
    if common.size == 0:
        raise ScenarioError(f"{a} and {b} have no frame time in common")
    return np.searchsorted(t_a, common), np.searchsorted(t_b, common)


def difference(a: np.ndarray, ref: np.ndarray) -> float:
    """max over frames of ‖a − ref‖₂ over the largest ‖ref‖₂ of a frame (absolute when ref is 0)."""
    frames = a.shape[0]
    delta = np.sqrt(np.sum((a - ref).reshape(frames, -1) ** 2, axis=1)).max()
    scale = np.sqrt(np.sum(ref.reshape(frames, -1) ** 2, axis=1)).max()
    return float(delta / scale) if scale > 0.0 else float(delta)


def compare(
    run: str | Path, ref: str | Path, noise: list[str | Path], components: list[str] | None = None
) -> list[Row]:
    """A row per output that RUN and REF both record (module docstring)."""
    if not noise:
        raise ScenarioError("compare: give at least one --noise run (the reference's code with another seed)")
    t_ref, ref_out = outputs(ref, components)
    if not ref_out:
        raise ScenarioError(f"{ref}: no outputs of {', '.join(components or ['any component'])} over time")
    others = {}
    for p in (run, *noise):
        t_other, out = outputs(p, components)
        others[str(p)] = (out, *_common_frames(t_other, t_ref, str(p), str(ref)))
    frames = min(len(j) for _, _, j in others.values())
    rows = []
    for name, (values, units) in ref_out.items():
        per_run = {}
        for path, (out, i, j) in others.items():
            if name not in out or out[name][0].shape[1:] != values.shape[1:]:
                raise ScenarioError(f"{path}: output {name} missing or of another shape than in {ref}")
            per_run[path] = (out[name][0][i], values[j])
        a, r = per_run[str(run)]
        rows.append(
            Row(
                name,
                units,
                difference(a, r),
                max(difference(*per_run[str(p)]) for p in noise),
                bool(a.shape == r.shape and a.tobytes() == r.tobytes()),
                frames,
            )
        )
    return rows


def table(rows: list[Row], factor: float) -> str:
    head = "| output | units | difference | noise | ratio | verdict |\n|---|---|---|---|---|---|"
    lines = [
        f"| {r.name} | {r.units} | {r.difference:.3g} | {r.noise:.3g} | {r.ratio:.3g} | {r.verdict(factor)} |"
        for r in rows
    ]
    return "\n".join([head, *lines])


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="kegon compare", description=first_paragraph(__doc__))
    ap.add_argument("run", help="run directory after the change")
    ap.add_argument("ref", help="run directory before the change (same scenario and seed)")
    ap.add_argument(
        "--noise", nargs="+", required=True, help="runs of the reference's code with only the noise changed"
    )
    ap.add_argument("--components", nargs="+", default=None, help="compare only these components' outputs")
    ap.add_argument("--factor", type=float, default=1.0, help="largest ratio to the noise that passes (default 1)")
    ap.add_argument("--check", action="store_true", help="exit 1 when an output is beyond the noise")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    rows = compare(a.run, a.ref, a.noise, a.components)
    beyond = [r.name for r in rows if r.verdict(a.factor) == "BEYOND"]
    if a.json:
        finite = lambda x: x if math.isfinite(x) else "inf"  # noqa: E731 (JSON has no infinity)
        data = [{**dataclasses.asdict(r), "ratio": finite(r.ratio), "verdict": r.verdict(a.factor)} for r in rows]
        print(json.dumps({"rows": data, "beyond": beyond}))
    else:
        print(table(rows, a.factor))
        worst = max(rows, key=lambda r: r.ratio)
        print(
            f"\n{len(rows)} outputs at {rows[0].frames} frames: {len(beyond)} beyond {a.factor:g}x the noise"
            + (f" ({', '.join(beyond)})" if beyond else "")
            + f"; the largest ratio {worst.ratio:.3g} ({worst.name})"
        )
    return 1 if a.check and beyond else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
