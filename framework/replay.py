"""Record what components exchange, and play a recording back as a component.

With ``output.exchange: true`` every port that some component consumes is written after every window
to ``exchange-fields.nc`` / ``exchange-particles.nc``. The ``replay`` implementation (any kind) reads
such a recording (or a run's frame files recorded every window) and publishes the recorded values at
the matching times, so that a component fed by nothing (the stream, the paper's algorithm A) is
computed once and replayed, and any component can be re-run alone against recorded inputs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import netCDF4
import numpy as np

from . import cfnetcdf as cfnc
from .core import Component, DataKind, Port, ScenarioError, param, readonly
from .core import Parameters as BaseParameters  # the nested class Parameters below shadows the name
from .output import NetCDFWriter


class ExchangeRecorder(NetCDFWriter):
    """Writes every consumed (exchanged) port after every window."""

    def __init__(self, run_dir: Path, ports: list[str] | None = None, resume_k: int | None = None):
        super().__init__(
            run_dir,
            record=list(ports or []),
            resume_frames=None if resume_k is None else resume_k + 1,
            stem="exchange-",
            every_window=True,
            terrain=False,
        )
        self.consumed = ports is None

    def start(self, sim):
        if self.consumed:
            self.record = sorted({f"{e.src}.{e.src_port}" for e in sim.plan.edges if not e.static})
        super().start(sim)


def _files(path: Path, source: str) -> tuple[Path, Path]:
    stem = "exchange-" if source == "exchange" else ""
    return path / f"{stem}fields.nc", path / f"{stem}particles.nc"


def _port_of(name: str, var) -> Port:
    attrs = {a: var.getncattr(a) for a in var.ncattrs()}
    cf = {
        k: attrs[k].tolist() if hasattr(attrs[k], "tolist") else attrs[k]
        for k in ("flag_values", "flag_meanings")
        if k in attrs
    }
    return Port(
        name,
        DataKind(attrs.get("kegon_kind", "scalar")),
        attrs.get("units", "1"),
        dtype=cfnc.port_dtype(var).name,
        dims=tuple(attrs.get("kegon_dims", "").split()),
        description=attrs.get("long_name", ""),
        group=attrs.get("kegon_group"),
        view=attrs.get("kegon_view"),
        color_by=attrs.get("kegon_color_by"),
        labels=_labels(var),
        attrs=cf,
        display=cfnc.display_of(var),
    )


def _labels(var) -> tuple[str, ...]:
    """The entries of a variable's last dimension, from the label variable its ``coordinates`` name."""
    grp = var.group()
    for name in getattr(var, "coordinates", "").split():
        label = grp.variables.get(name)
        if label is not None and var.dimensions and label.dimensions[:1] == var.dimensions[-1:]:
            return tuple(cfnc.read_labels(label))
    return ()


class Replay(Component):
    """Publishes a recorded component's outputs at the recorded times (held between them)."""

    kind = "*"
    impl = "replay"

    class Parameters(BaseParameters):
        path: str = param(..., description="run directory holding the recording")
        component: str = param(..., description="name of the recorded component in that run")
        source: Literal["exchange", "frames"] = param(
            "exchange", description="exchange: the per-window exchange recording; frames: the output frames"
        )

    @classmethod
    def ports(cls, params):
        fields, parts = _files(Path(params.path), params.source)
        if not fields.exists() and not parts.exists():
            raise ScenarioError(
                f"path: {params.path} holds no {params.source} recording "
                f"({fields.name} / {parts.name}); record one with output.exchange: true"
            )
        outputs = []
        for f in (fields, parts):
            if not f.exists():
                continue
            with netCDF4.Dataset(f) as ds:
                if params.component not in ds.groups:
                    continue
                for _, grp in _walk(ds.groups[params.component]):
                    for name, var in grp.variables.items():
                        if "kegon_kind" in var.ncattrs():
                            outputs.append(_port_of(name, var))
        if not outputs:
            raise ScenarioError(f"component: {params.component!r} was not recorded in {params.path}")
        return (), tuple(outputs)

    def setup(self, context):
        super().setup(context)
        fields, parts = _files(Path(self.params.path), self.params.source)
        self._files = [netCDF4.Dataset(f) for f in (fields, parts) if f.exists()]
        for ds in self._files:
            ds.set_auto_mask(False)
        self._vars = {}  # port -> (group, variable)
        for ds in self._files:
            if self.params.component in ds.groups:
                for _, grp in _walk(ds.groups[self.params.component]):
                    for name, var in grp.variables.items():
                        if "kegon_kind" in var.ncattrs():
                            self._vars[name] = (grp, var)
        # the time axis and the ragged ranges of each group, read once (not every window)
        self._times, self._ranges = {}, {}
        for grp, _ in self._vars.values():
            key = grp.path
            if key not in self._times:
                self._times[key] = cfnc.times(grp)
                if "particle_count" in grp.variables:
                    self._ranges[key] = cfnc.frame_ranges(grp)
        self.t = context.t_start

    def _index(self, grp) -> int:
        times = self._times[grp.path]
        i = int(np.searchsorted(times, self.t + 1e-9, side="right")) - 1
        if i < 0:
            raise ScenarioError(f"{self.name}: the recording starts at {times[0]:g} s, after t = {self.t:g} s")
        return i

    def do_step(self, t, dt):
        self.t = t + dt

    def get_outputs(self, names=None):
        out = {}
        for name, (grp, var) in self._vars.items():
            if names is not None and name not in names:
                continue
            i = self._index(grp)
            if var.dimensions and var.dimensions[0] == "particle":
                offsets, counts = self._ranges[grp.path]
                data = var[int(offsets[i]) : int(offsets[i] + counts[i])]
            else:
                data = var[i]
            out[name] = readonly(np.asarray(data, dtype=cfnc.port_dtype(var)), copy=False)
        return out

    def get_state(self):
        return {"t": self.t}

    def set_state(self, state):
        self.t = state["t"]

    def terminate(self):
        for ds in self._files:
            ds.close()
        self._files = []


def _walk(grp, prefix=""):
    yield prefix, grp
    for name, sub in grp.groups.items():
        yield from _walk(sub, f"{prefix}/{name}")
